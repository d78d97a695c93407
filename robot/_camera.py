"""Camera sources for closed-loop shaping: the virtual robot's camera and a lab's camera.

The host asks for a frame after the pinches of a segment, while the Stabilizer holds the
wire; a source answers with a :class:`plancore.closed_loop.Measurement`: the joints of
the bent part in the robot's lab frame (``docs/closed_loop.md``).

- :class:`VirtualCamera`: in process, from a :class:`VirtualBenchHardware`'s true wire,
  with Gaussian noise;
- :class:`FolderCamera`: the file exchange a lab connects without Python: the host
  writes ``request-NNNN.json``, the camera program answers ``frame-NNNN.json``;
- :func:`serve_folder_camera`: the virtual robot's side of that exchange
  (``plan-tip firmware-sim`` runs it, so ``--camera sim`` works across processes).
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from plancore.closed_loop import MODES, Measurement, simulate_measurement
from plancore.fileio import write_atomic

from ._errors import RobotError


class CameraError(RobotError):
    """No usable frame from the camera (the message says what to check)."""


def default_sim_folder(address: str) -> Path:
    """The folder where the virtual robot at ``address`` (HOST:PORT) serves its camera."""
    safe = "".join(ch if ch.isalnum() else "-" for ch in address)
    return Path(tempfile.gettempdir()) / f"tipplan-sim-camera-{safe}"


class VirtualCamera:
    """Frames of the virtual bench's wire (lab frame) with noise ``sigma_mm``."""

    def __init__(self, hardware: Any, sigma_mm: float = 0.05, mode: str = "3d",
                 rng: np.random.Generator | None = None) -> None:
        self.hardware, self.sigma_mm, self.mode = hardware, float(sigma_mm), mode
        self.rng = rng if rng is not None else np.random.default_rng()

    def measure(self, segments_bent: int, frame: int) -> Measurement:
        wire = self.hardware.wire
        if wire is None:
            raise CameraError("virtual camera: no wire in the robot")
        pts = wire.state.points
        if pts.shape[0] - 1 != segments_bent:
            raise CameraError(f"virtual camera: {pts.shape[0] - 1} segments protrude, the "
                              f"host expects {segments_bent}")
        return simulate_measurement(pts, self.sigma_mm, self.mode, self.rng)


def request_path(folder: Path, frame: int) -> Path:
    return folder / f"request-{frame:04d}.json"


def frame_path(folder: Path, frame: int) -> Path:
    return folder / f"frame-{frame:04d}.json"


class FolderCamera:
    """A camera behind a folder of files (``docs/closed_loop.md``, "Camera folder").

    Parameters
    ----------
    folder : the exchange folder (created if missing)
    timeout_s : how long to wait for a frame
    sigma_mm : default noise per point and axis if a frame does not state it
    sleep : injectable for tests
    """

    def __init__(self, folder: str | os.PathLike, *, timeout_s: float = 60.0,
                 sigma_mm: float = 0.05, mode: str = "3d",
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.folder = Path(folder)
        if not (timeout_s > 0 and math.isfinite(timeout_s)):
            raise CameraError(f"--camera-timeout must be a positive number of seconds, got "
                              f"{timeout_s!r}")
        self.timeout_s, self.sigma_mm, self.mode, self.sleep = timeout_s, sigma_mm, mode, sleep
        if self.folder.exists() and not self.folder.is_dir():
            raise CameraError(f"camera folder {self.folder} is a file, not a folder: give the "
                              "folder the camera program reads requests from and writes "
                              "frames to")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CameraError(f"camera folder {self.folder}: cannot create ({exc.strerror})"
                              ) from None

    def measure(self, segments_bent: int, frame: int) -> Measurement:
        answer = frame_path(self.folder, frame)
        if not answer.exists():  # a resumed job may find the frame already there
            write_atomic(request_path(self.folder, frame), json.dumps(
                {"format": "tipplan.camera-request", "version": 1, "frame": frame,
                 "segments_bent": segments_bent, "mode": self.mode,
                 "sigma_mm": self.sigma_mm}) + "\n")
        waited = 0.0
        while not answer.exists():
            if waited >= self.timeout_s:
                raise CameraError(f"no frame {answer.name} in {self.folder} after "
                                  f"{self.timeout_s:g} s: is the camera program running and "
                                  "watching that folder? (the job is saved: run the same "
                                  "command again to continue)")
            self.sleep(0.02)
            waited += 0.02
        fix = (f"; replace {answer.name} with a corrected frame (or delete it to be asked "
               "again) and run the same command to continue")
        try:
            doc = json.loads(answer.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise CameraError(f"camera frame {answer}: unreadable ({exc}); write it atomically "
                              f"(to a temporary name, then rename){fix}") from None
        if not isinstance(doc, dict):
            raise CameraError(f"camera frame {answer}: expected a JSON object, got "
                              f"{type(doc).__name__}{fix}")
        if "error" in doc:
            raise CameraError(f"camera frame {answer}: the camera reports an error: "
                              f"{doc['error']}{fix}")
        if doc.get("frame") != frame or isinstance(doc.get("frame"), bool):
            raise CameraError(f"camera frame {answer}: its \"frame\" is {doc.get('frame')!r}, "
                              f"expected {frame} (the number in the file name){fix}")
        if "points_mm" not in doc:
            raise CameraError(f"camera frame {answer}: no \"points_mm\"{fix}")
        try:
            pts = np.asarray(doc["points_mm"], dtype=float)
        except (TypeError, ValueError):
            raise CameraError(f"camera frame {answer}: \"points_mm\" must be a list of rows "
                              f"of numbers (mm){fix}") from None
        try:
            return Measurement(segments_bent, pts, float(doc.get("sigma_mm", self.sigma_mm)),
                               str(doc.get("mode", self.mode)))
        except (TypeError, ValueError) as exc:
            text = str(exc).replace("measurement.", "")
            raise CameraError(f"camera frame {answer}: {text}{fix}") from None


_REQUEST_NAME = re.compile(r"request-(\d+)\.json")


def _answer_request(req: Path, frame: int, hardware: Any, sigma_mm: float,
                    rng: np.random.Generator) -> dict[str, Any]:
    """The frame document answering one request file (an error document if it is bad)."""
    try:
        doc = json.loads(req.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return {"frame": frame, "error": f"request {req.name} is not readable JSON ({exc})"}
    if not isinstance(doc, dict):
        return {"frame": frame, "error": f"request {req.name}: expected a JSON object, got "
                                         f"{type(doc).__name__}"}
    if doc.get("frame") != frame or isinstance(doc.get("frame"), bool):
        return {"frame": frame, "error": f"request {req.name}: its \"frame\" is "
                                         f"{doc.get('frame')!r}, expected {frame}"}
    segments = doc.get("segments_bent")
    if not isinstance(segments, int) or isinstance(segments, bool) or segments < 1:
        return {"frame": frame, "error": f"request {req.name}: \"segments_bent\" must be an "
                                         f"integer >= 1, got {segments!r}"}
    mode = doc.get("mode", "3d")
    if mode not in MODES:
        return {"frame": frame, "error": f"request {req.name}: \"mode\" is {mode!r}; "
                                         f"allowed: one of {MODES}"}
    try:
        meas = VirtualCamera(hardware, sigma_mm, mode, rng).measure(segments, frame)
    except (ValueError, RobotError) as exc:
        return {"frame": frame, "error": str(exc)}
    return {"format": "tipplan.camera-frame", "version": 1, "frame": frame,
            **meas.to_dict()}


def serve_folder_camera(folder: str | os.PathLike, hardware: Any, *, sigma_mm: float = 0.05,
                        rng: np.random.Generator | None = None,
                        stop: threading.Event | None = None, poll_s: float = 0.02) -> None:
    """Answer camera requests in ``folder`` from the virtual bench (runs until ``stop``).

    A request that cannot be answered (not JSON, fields missing or wrong, no wire) gets a
    frame file holding ``{"frame": N, "error": "..."}`` (N from the request's file name),
    which the host reports in one line; the camera keeps serving. A file whose name is
    not ``request-NNNN.json`` is left alone.
    """
    path = Path(folder)
    path.mkdir(parents=True, exist_ok=True)
    rng = rng if rng is not None else np.random.default_rng()
    stop = stop or threading.Event()
    while not stop.is_set():
        for req in sorted(path.glob("request-*.json")):
            match = _REQUEST_NAME.fullmatch(req.name)
            if match is None:
                continue
            frame = int(match.group(1))
            body = _answer_request(req, frame, hardware, sigma_mm, rng)
            try:
                write_atomic(frame_path(path, frame), json.dumps(body) + "\n")
                req.unlink(missing_ok=True)
            except OSError:
                continue  # the folder went away or is read-only: try again next poll
        stop.wait(poll_s)
