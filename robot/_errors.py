"""User-facing errors of the robot package, all :class:`plancore.TipplanError` subclasses.

The CLI prints their message as one line and exits 2, so each message names the
problem and the fix.
"""

from __future__ import annotations

from plancore import TipplanError


class RobotError(TipplanError):
    """Base of every error the robot package raises for input, files or hardware."""


class ProfileError(RobotError, ValueError):
    """A robot profile file is missing, malformed or holds an out-of-range value."""


class PlanRefusedError(RobotError):
    """A plan may not run on this robot (other profile or calibration, outside limits)."""


class ExportParseError(RobotError, ValueError):
    """An exported file (CSV, LRA, firmware text) cannot be read back."""


class LinkError(RobotError):
    """The robot cannot be reached or stopped answering; the job can be resumed."""


class RobotBusyError(LinkError):
    """Another host holds the robot's session; nothing was sent."""


class StepTimeoutError(LinkError):
    """A step did not finish within the host's overall deadline (``busy`` for too long)."""


class ProtocolError(LinkError):
    """The firmware answered something the protocol does not allow."""


class FirmwareError(RobotError):
    """The firmware refused a command (``er`` reply) or reports a halt."""

    def __init__(self, message: str, code: str = "") -> None:
        super().__init__(message)
        self.code = code


class FirmwareRebootedError(RobotError):
    """The firmware restarted during a job: the host stops and asks the user."""

    def __init__(self, message: str, boot_id: str = "") -> None:
        super().__init__(message)
        self.boot_id = boot_id


class EmergencyStopError(RobotError):
    """An emergency stop was sent or reported; motion is halted until the board restarts."""


class JournalError(RobotError):
    """The send journal next to the plan is unreadable or belongs to another plan."""


class SendCancelledError(RobotError):
    """The user declined the confirmation; nothing more was sent."""
