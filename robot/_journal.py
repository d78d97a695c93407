"""The send journal: a file next to the plan so that a crashed host resumes its job.

JSON Lines. Line 1, the header, is written atomically (and fsynced) before the job
starts on the robot: journal format and version, plan and profile SHA-256, the job id
sent to the firmware, the firmware's boot id at that moment, the port and the step
count. Then one ``{"acked": ORDINAL}`` line per step the firmware confirmed, and
``{"done": true}`` when the job completed.

The firmware, not the journal, is the authority on the last executed step (the host
asks it after every reconnect), so acked lines are flushed but not fsynced: a lost
tail costs nothing. What the journal adds is the job id and boot id: they tell a
restarted host which job to resume and whether the firmware restarted meanwhile.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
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
    """

    header: dict[str, Any]
    last_acked: int
    done: bool

    @property
    def plan_sha256(self) -> str:
        return str(self.header["plan_sha256"])

    @property
    def job(self) -> str:
        return str(self.header["job"])

    @property
    def boot_id(self) -> str:
        return str(self.header["boot_id"])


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
        last, done = -1, False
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
        return JournalState(header=header, last_acked=last, done=done)

    def start(self, **header: Any) -> None:
        """Begin a new journal (replacing any old one) with ``header`` fields."""
        self.close()
        line = json.dumps({"format": JOURNAL_FORMAT, "version": JOURNAL_VERSION, **header},
                          sort_keys=True)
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
        """Record completion (fsynced) and close."""
        self._append({"done": True})
        if self._fh is not None:
            os.fsync(self._fh.fileno())
        self.close()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
