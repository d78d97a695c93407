"""robot: from a sealed plan to motor-level steps, to files, and to the robot's firmware.

- profile: :func:`load_profile` (TOML, validated), :class:`RobotProfile` with
  ``hardware_limits()`` and ``calibration()``;
- plans: :func:`read_plan`, :func:`check_plan` (refusals before any motion);
- compiler: :func:`compile_plan` -> :class:`Program` of :class:`Step` (the paper's
  six-step roll-bend-advance cycle, motor units, stable ids);
- exports: :data:`FORMATS` registry, :func:`export_program` (json, csv, lra, ybc,
  firmware) with parsers;
- link: :func:`open_port` (no board reset), :class:`Link`, :func:`send_program`
  (journal, resume, reboot detection, e-stop) on the reusable core :func:`stream_steps`;
  :func:`load_secret` (the shared secret of authenticated links);
- virtual robot: :class:`VirtualBenchHardware`, :class:`VirtualFirmware`,
  :class:`VirtualBench` (in-process, fault injection), :func:`serve_tcp`,
  :func:`serve_pty`; :func:`run_schedule` runs one seeded fault schedule.

The protocol is specified in ``docs/protocol.md``.
"""

from ._auth import AuthError, load_secret
from ._clock import Clock, ManualClock, SystemClock
from ._compiler import Move, Program, Step, StepId, compile_plan, plan_rolls, wrap_angle
from ._errors import (
    EmergencyStopError,
    ExportParseError,
    FirmwareError,
    FirmwareRebootedError,
    JournalError,
    LinkError,
    PlanRefusedError,
    ProfileError,
    ProtocolError,
    RobotBusyError,
    RobotError,
    SendCancelledError,
    StepTimeoutError,
)
from ._exports import (
    FORMATS,
    BendTable,
    ExportFormat,
    FirmwareProgram,
    SegmentTable,
    decompile_steps,
    export_program,
)
from ._firmware_sim import (
    FirmwareSettings,
    MechanicalFaultError,
    PinchRecord,
    VirtualBenchHardware,
    VirtualFirmware,
)
from ._harness import ScheduleResult, run_schedule
from ._journal import Journal, JournalState
from ._link import ConnectionLostError, Hello, Link, LinkStats, LinkTimeouts, clear_hupcl, open_port
from ._plan import CheckedPlan, check_plan, read_plan
from ._profile import PinchLevel, RobotProfile, default_profile_text, load_profile, parse_profile
from ._protocol import (
    ESTOP_LINE,
    PROTOCOL_VERSION,
    crc16,
    decode_frame,
    decode_reply,
    encode_frame,
    encode_reply,
)
from ._schema import plan_schema
from ._sender import SendReport, send_program, stream_steps
from ._sim_transport import (
    FaultInjector,
    FaultSpec,
    HostCrashError,
    MemoryPort,
    VirtualBench,
    open_pty,
    serve_pty,
    serve_tcp,
)

# the closed loop pulls in the estimator (scipy.stats): imported on first use, so that a
# plain plan or send does not pay for it
_LAZY = {"ClosedLoopJob": "._closed_loop", "closed_loop_options": "._closed_loop",
         "send_closed_loop": "._closed_loop"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ESTOP_LINE",
    "FORMATS",
    "PROTOCOL_VERSION",
    "AuthError",
    "BendTable",
    "CheckedPlan",
    "Clock",
    "ClosedLoopJob",
    "ConnectionLostError",
    "EmergencyStopError",
    "ExportFormat",
    "ExportParseError",
    "FaultInjector",
    "FaultSpec",
    "FirmwareError",
    "FirmwareProgram",
    "FirmwareRebootedError",
    "FirmwareSettings",
    "Hello",
    "HostCrashError",
    "Journal",
    "JournalError",
    "JournalState",
    "Link",
    "LinkError",
    "LinkStats",
    "LinkTimeouts",
    "ManualClock",
    "MechanicalFaultError",
    "MemoryPort",
    "Move",
    "PinchLevel",
    "PinchRecord",
    "PlanRefusedError",
    "ProfileError",
    "Program",
    "ProtocolError",
    "RobotBusyError",
    "RobotError",
    "RobotProfile",
    "ScheduleResult",
    "SegmentTable",
    "SendCancelledError",
    "SendReport",
    "Step",
    "StepTimeoutError",
    "StepId",
    "SystemClock",
    "VirtualBench",
    "VirtualBenchHardware",
    "VirtualFirmware",
    "check_plan",
    "closed_loop_options",
    "clear_hupcl",
    "compile_plan",
    "crc16",
    "decode_frame",
    "decode_reply",
    "decompile_steps",
    "default_profile_text",
    "encode_frame",
    "encode_reply",
    "export_program",
    "load_profile",
    "load_secret",
    "open_port",
    "open_pty",
    "parse_profile",
    "plan_rolls",
    "plan_schema",
    "read_plan",
    "run_schedule",
    "send_closed_loop",
    "send_program",
    "serve_pty",
    "serve_tcp",
    "stream_steps",
    "wrap_angle",
]
