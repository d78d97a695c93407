"""The output folder: never lose a user's file, and tell a complete run from a partial one.

One mechanism, used by :func:`tipplan_cli.pipeline.write_outputs` for every file a run
writes (files added there later go through it by asking :meth:`OutputFolder.path`):

- a **manifest**, ``plan-tip-manifest.json``, lists every file the tool wrote in the
  folder with its SHA-256. A run replaces or removes a file only if the manifest lists
  it and its content is unchanged (the tool wrote it and nobody edited it since); any
  other file at a name the run writes (a user's file, the run's own input, a file the
  user edited) stops the run *before any work* with one line saying what to do;
- **completeness**: a run first rewrites the manifest with ``"complete": false``, adds
  each name to it before writing that file, and ends by writing it with
  ``"complete": true`` and the hashes (atomically: the commit point). A reader (or
  :func:`folder_status`) that finds ``complete`` false, or a hash that differs, knows
  the folder holds a partial run (killed, or failed half-way);
- every file is written atomically (a temporary file in the folder, then a rename);
  temporary files that a killed run left behind are removed by the next run;
- ``--out`` is checked before work: not a file, not the file-system root, writable.

Only stdlib; nothing here knows what the files contain.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

from plancore import TipplanError
from plancore.fileio import write_atomic

MANIFEST = "plan-tip-manifest.json"
MANIFEST_FORMAT = "tipplan.output-manifest"
MANIFEST_VERSION = 1
# plancore.fileio.write_atomic's temporary names: ".<name>.<8 random chars>.tmp"
_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")


class OutputFolderError(TipplanError):
    """The output folder cannot be used as asked (the message says why and what to do)."""


def _sha256(path: Path) -> str | None:
    h = hashlib.sha256()
    try:
        with path.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return None
    return h.hexdigest()


def _valid_name(name: str) -> bool:
    """A relative path inside the folder: no absolute path, no '..', no backslash."""
    parts = name.split("/")
    return (bool(name) and "\\" not in name and not name.startswith("/")
            and all(part not in ("", ".", "..") for part in parts))


def read_manifest(folder: str | os.PathLike) -> dict[str, Any] | None:
    """The folder's manifest, or None if there is none (or it is not one of ours)."""
    p = Path(folder) / MANIFEST
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if (not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT
            or not isinstance(doc.get("files"), dict)):
        return None
    return doc


def folder_status(folder: str | os.PathLike) -> str:
    """``"complete"``, ``"partial"`` (killed or failed run, or files changed since) or
    ``"none"`` (no manifest: not a plan-tip output folder)."""
    doc = read_manifest(folder)
    if doc is None:
        return "none"
    if doc.get("complete") is not True:
        return "partial"
    for name, digest in doc["files"].items():
        if not isinstance(digest, str) or _sha256(Path(folder) / name) != digest:
            return "partial"
    return "complete"


def check_writable_dir(path: Path, what: str) -> None:
    """Refuse ``path`` as an output folder: a file, the root, or not writable."""
    p = path.expanduser()
    resolved = p.resolve()
    if resolved == Path(resolved.anchor):
        raise OutputFolderError(f"{what} {path} is the file-system root; give a folder of its "
                                "own, e.g. --out plan-tip-out")
    if p.exists() and not p.is_dir():
        raise OutputFolderError(f"{what} {path} is a file, not a folder; give a folder (it is "
                                "created if missing)")
    probe = p
    while not probe.exists():  # the nearest existing ancestor must let us create it
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise OutputFolderError(f"{what} {path}: {probe} is a file, so the folder cannot be "
                                "created")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputFolderError(f"{what} {path}: {probe} is not writable by this user; choose "
                                "another folder")


def check_output_file(path: Path, *, protect: Iterable[Path] = (), what: str = "--out"
                      ) -> None:
    """Refuse ``path`` as a single output file before any work.

    ``protect`` are input files the write must never replace (the plan being exported).
    """
    p = path.expanduser()
    if p.is_dir():
        raise OutputFolderError(f"{what} {path} is a folder; give a file name, e.g. "
                                f"{what} {Path(path) / 'plan.csv'}")
    for keep in protect:
        try:
            same = p.exists() and p.samefile(keep)
        except OSError:
            same = False
        if same:
            raise OutputFolderError(f"{what} {path} is the input {keep} itself: writing would "
                                    "replace it; give another file name")
    if p.name.endswith(".journal"):
        raise OutputFolderError(f"{what} {path} looks like a send journal; give another name")
    check_writable_dir(p.parent if str(p.parent) else Path("."), f"the folder of {what}")


def remove_stale_temps(folder: Path, names: Iterable[str] | None = None) -> list[Path]:
    """Remove temporary files of :func:`plancore.fileio.write_atomic` left in ``folder`` by
    a killed run (for the given target ``names``; None = any name). Returns them."""
    wanted = None if names is None else set(names)
    removed = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP_RE.match(entry.name)
        if m and (wanted is None or m.group("name") in wanted) and entry.is_file():
            try:
                entry.unlink()
                removed.append(entry)
            except OSError:
                pass
    return removed


class OutputFolder:
    """A run's output folder (see module docstring).

    Parameters
    ----------
    path : the folder (created if missing)
    inputs : option name -> input file of the run, for messages when the run would
        replace one of them (``{"--target": Path("D/target.csv")}``)

    Use :meth:`check` before the work, then ``with folder: folder.path(name) ...``.
    """

    def __init__(self, path: str | os.PathLike, *,
                 inputs: Mapping[str, str | os.PathLike | None] | None = None) -> None:
        self.root = Path(path)
        self.inputs = {k: Path(v) for k, v in (inputs or {}).items() if v is not None}
        self._old: dict[str, str | None] = {}
        self._written: list[str] = []
        self._open = False

    # -- before the work --------------------------------------------------------------
    def _owned(self) -> dict[str, str | None]:
        """Files the tool wrote here: name -> SHA-256 (None: a killed run was writing it)."""
        doc = read_manifest(self.root)
        if doc is None:
            return {}
        return {str(k): (v if isinstance(v, str) else None) for k, v in doc["files"].items()
                if isinstance(k, str) and _valid_name(k)}

    def _may_replace(self, name: str, owned: dict[str, str | None]) -> bool:
        p = self.root / name
        if not p.exists() and not p.is_symlink():
            return True
        if p.is_symlink() or not p.is_file() or name not in owned:
            return False
        return owned[name] is None or _sha256(p) == owned[name]

    def check(self, names: Iterable[str]) -> None:
        """Refuse now, before any work, what the run could not do safely.

        ``names`` are the files the run may write. Raises :class:`OutputFolderError`
        for a bad folder, or a file at one of ``names`` that the tool did not write (a
        user's file, one of the run's inputs, a file edited since).
        """
        check_writable_dir(self.root, "--out")
        owned = self._owned()
        for name in names:
            if self._may_replace(name, owned):
                continue
            p = self.root / name
            for option, given in self.inputs.items():
                try:
                    same = given.exists() and p.samefile(given)
                except OSError:
                    same = False
                if same:
                    raise OutputFolderError(
                        f"{option} {given} is inside --out {self.root} and this run writes "
                        f"{name} there: it would replace its own input; copy the file "
                        "elsewhere or pass --out another folder")
            raise OutputFolderError(
                f"{p} was not written by plan-tip (or was changed since): this run would "
                f"replace it; move it away or pass --out another folder (plan-tip only "
                f"replaces files listed in {MANIFEST})")

    # -- the run ------------------------------------------------------------------------
    def _write_manifest(self, files: dict[str, str | None], complete: bool) -> None:
        doc = {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "complete": complete,
               "written_at": datetime.now(UTC).isoformat(timespec="seconds"),
               "files": dict(sorted(files.items()))}
        try:
            write_atomic(self.root / MANIFEST, json.dumps(doc, indent=2) + "\n")
        except OSError as exc:
            raise OutputFolderError(f"--out {self.root}: cannot write {MANIFEST} "
                                    f"({exc.strerror})") from None

    def __enter__(self) -> OutputFolder:
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputFolderError(f"--out {self.root}: cannot create the folder "
                                    f"({exc.strerror})") from None
        self._old = self._owned()
        remove_stale_temps(self.root)
        for sub in {(self.root / n).parent for n in self._old} - {self.root}:
            remove_stale_temps(sub)
        # from here on a reader sees a partial run until the final manifest is written
        self._pending = dict(self._old)
        self._write_manifest(self._pending, complete=False)
        self._written, self._open = [], True
        return self

    def path(self, name: str) -> Path:
        """Claim ``name`` for this run and return where to write it (atomically)."""
        if not self._open:
            raise RuntimeError("OutputFolder.path outside 'with folder:'")
        if not _valid_name(name) or name == MANIFEST:
            raise ValueError(f"output name {name!r}: a relative path inside the folder "
                             "(a/b.txt) is required")
        if name not in self._written:
            if not self._may_replace(name, self._old):
                self.check([name])  # raises with the right message
            (self.root / name).parent.mkdir(parents=True, exist_ok=True)
            self._written.append(name)
            # listed before it is written, as "being written" (its old hash no longer
            # holds): a run killed now leaves a manifest that still owns the file
            self._pending[name] = None
            self._write_manifest(self._pending, complete=False)
        return self.root / name

    def __fspath__(self) -> str:
        """The folder's path: code that takes ``Path(out)`` writes there; hand what it
        wrote to :meth:`adopt`."""
        return os.fspath(self.root)

    def adopt(self, paths: Iterable[str | os.PathLike]) -> None:
        """Claim files that code handed the plain path wrote inside the folder (after
        the fact: :meth:`check` with their names beforehand is what protects a user's
        file at those names)."""
        root = self.root.resolve()
        for p in paths:
            try:
                rel = Path(p).resolve().relative_to(root).as_posix()
            except ValueError:
                continue  # outside the folder: not ours to track
            if rel not in self._written:
                self._written.append(rel)

    def __truediv__(self, name: str) -> Path:
        """``folder / "report.png"``: :meth:`path`, so code written for a plain folder
        path goes through the manifest unchanged."""
        return self.path(name)

    def write(self, name: str, data: str | bytes) -> Path:
        """Write ``data`` to ``name`` atomically (claims it)."""
        target = self.path(name)
        try:
            return write_atomic(target, data)
        except OSError as exc:
            raise OutputFolderError(f"cannot write {target} ({exc.strerror})") from None

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._open = False
        if exc_type is not None:
            return  # the manifest stays "complete": false: a partial run, said so
        files: dict[str, str | None] = {}
        for name in self._written:
            files[name] = _sha256(self.root / name)
        # an earlier run's files that this run did not rewrite would be taken for its own
        for name, digest in self._old.items():
            if name in files:
                continue
            p = self.root / name
            if p.is_file() and (digest is None or _sha256(p) == digest):
                try:
                    p.unlink()
                except OSError:
                    files[name] = _sha256(p)
                    continue
                if p.parent != self.root:
                    with contextlib.suppress(OSError):  # only if empty: never a user's file
                        p.parent.rmdir()
        self._write_manifest({k: v for k, v in files.items() if v is not None}, complete=True)
