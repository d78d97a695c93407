"""User errors of the anatomy package; each derives from :class:`plancore.TipplanError`.

A front end prints the message (one line, naming the problem and the fix) and exits
non-zero; programming errors still surface as tracebacks.
"""

from __future__ import annotations

from plancore import TipplanError


class AnatomyError(TipplanError):
    """Base class of every anatomy error caused by input files or options."""


class MeshFileError(AnatomyError):
    """A mesh file is missing, unreadable, of an unknown format, or has no triangles."""


class UnitsError(AnatomyError):
    """The mesh's size contradicts the stated units (e.g. a metres mesh read as mm)."""


class CoordinateSystemError(AnatomyError):
    """An unknown or contradictory coordinate system (RAS/LPS)."""


class CenterlineError(AnatomyError):
    """Centerlines cannot be computed or read (no open ends, no interior, bad file)."""


class BackendUnavailableError(CenterlineError):
    """A requested centerline backend (VMTK) is not installed or failed to run."""


class LandmarkError(AnatomyError):
    """A landmarks file is unreadable, or a landmark name is unknown."""


class PathNameError(AnatomyError):
    """A path name is not of the form ``a_b`` with two valid end names."""


class NoPathError(AnatomyError):
    """No path along the vessel connects the two named ends."""


class TargetWindowError(AnatomyError):
    """The requested tip window does not fit on the path."""
