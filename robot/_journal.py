"""The send journal: a file next to the plan so that a crashed host resumes its job.

JSON Lines. Line 1, the header, is written atomically (and fsynced) before the job
starts on the robot: journal format and version, plan and profile SHA-256, the job id
sent to the firmware, the firmware's boot id at that moment, the port and the step
count, and ``started_at`` (UTC, ISO 8601). Then one ``{"acked": ORDINAL}`` line per
step the firmware confirmed, and ``{"done": true, "at": ISO}`` when the job completed.
A completed journal makes the host refuse to send the same plan again without
``--restart``: the wire it shaped is already bent.

The firmware, not the journal, is the authority on the last executed step (the host
asks it after every reconnect), so acked lines are flushed but not fsynced: a lost
tail costs nothing. What the journal adds is the job id and boot id: they tell a
restarted host which job to resume and whether the firmware restarted meanwhile.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from plancore.fileio import write_atomic

from ._errors import JournalError

JOURNAL_FORMAT = "tipplan.send-journal"
JOURNAL_VERSION = 1


@dataclass(frozen=True)
class JournalState:
    """What a journal file says.

    Attributes
    ----------
    header : dict, the first line (plan_sha256, profile_sha256, job, boot_id, port, n_steps)
    last_acked : int, highest confirmed step ordinal (-1 if none)
    done : bool, the job completed
    finished_at : str or None, UTC ISO 8601 time of completion (None if unknown or not done)
    """

    header: dict[str, Any]
    last_acked: int
    done: bool
    finished_at: str | None = None

    @property
    def plan_sha256(self) -> str:
        return str(self.header["plan_sha256"])

    @property
    def job(self) -> str:
        return str(self.header["job"])

    @property
    def boot_id(self) -> str:
        return str(self.header["boot_id"])


def _utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def local_time_text(iso: str | None) -> str | None:
    """``2024-05-01T12:03:00+00:00`` -> ``2024-05-01 14:03`` in local time; None if unparsable."""
    if not iso:
        return None
    try:
        return datetime.fromisoformat(iso).astimezone().strftime("%Y-%m-%d %H:%M")
    except ValueError:
        return None


class Journal:
    """Reader and writer of one journal file."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._fh: IO[str] | None = None

    @staticmethod
    def path_for(plan_path: str | os.PathLike) -> Path:
        """``plan.json`` -> ``plan.json.journal`` in the same folder."""
        p = Path(plan_path)
        return p.with_name(p.name + ".journal")

    def load(self) -> JournalState | None:
        """The journal's state, or None if there is no journal file."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise JournalError(f"journal {self.path}: cannot read ({exc.strerror})") from None
        lines = text.splitlines()
        try:
            header = json.loads(lines[0]) if lines else None
        except json.JSONDecodeError:
            header = None
        if (not isinstance(header, dict) or header.get("format") != JOURNAL_FORMAT
                or header.get("version") != JOURNAL_VERSION
                or not {"plan_sha256", "job", "boot_id", "n_steps"} <= set(header)):
            raise JournalError(f"journal {self.path}: not a version-{JOURNAL_VERSION} send "
                               "journal; move it away if it is not needed")
        last, done, finished_at = -1, False, None
        for i, line in enumerate(lines[1:], start=2):
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                if i == len(lines):  # a torn last line from a crash: ignore it
                    break
                raise JournalError(f"journal {self.path}: line {i} is not JSON") from None
            if isinstance(entry, dict) and isinstance(entry.get("acked"), int):
                last = max(last, entry["acked"])
            elif isinstance(entry, dict) and entry.get("done") is True:
                done = True
                at = entry.get("at")
                finished_at = at if isinstance(at, str) else None
        return JournalState(header=header, last_acked=last, done=done, finished_at=finished_at)

    def start(self, **header: Any) -> None:
        """Begin a new journal (replacing any old one) with ``header`` fields."""
        self.close()
        line = json.dumps({"format": JOURNAL_FORMAT, "version": JOURNAL_VERSION,
                           "started_at": _utc_now(), **header}, sort_keys=True)
        write_atomic(self.path, line + "\n")

    def _append(self, entry: dict[str, Any]) -> None:
        if self._fh is None:
            self._fh = self.path.open("a", encoding="utf-8")
        self._fh.write(json.dumps(entry) + "\n")
        self._fh.flush()

    def ack(self, ordinal: int) -> None:
        """Record that the firmware confirmed step ``ordinal``."""
        self._append({"acked": int(ordinal)})

    def finish(self) -> None:
        """Record completion with the time (fsynced) and close."""
        self._append({"done": True, "at": _utc_now()})
        if self._fh is not None:
            os.fsync(self._fh.fileno())
        self.close()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
