"""The study folder: manifest, append-only journals, and the result tables.

- ``study.json``: what the study is (seed, paths, source, wire, calibration); a rerun with
  other settings in the same folder is refused, the same settings resume it;
- ``cases.jsonl`` / ``patients.jsonl``: one JSON line per finished case / built patient,
  appended and flushed to disk as each arrives (a kill loses at most the line being
  written, which is ignored on reading);
- ``results.parquet`` + ``results.csv`` and ``patients.parquet`` + ``patients.csv``: the
  journals as tables (pandas), rewritten atomically while the study runs and at its end.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from plancore import TipplanError
from plancore.fileio import write_atomic

MANIFEST = "study.json"
CASES = "cases.jsonl"
PATIENTS = "patients.jsonl"


def _clean(value: Any) -> Any:
    """JSON-safe: NaN -> None, numpy scalars -> Python."""
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def read_jsonl(path: Path, key: str | None = None) -> list[dict[str, Any]]:
    """Rows of a JSON-lines journal; a torn last line (a kill mid-write) is skipped, and so
    is a line that is not a JSON object (with ``key``: one that lacks it)."""
    if not path.exists():
        return []
    rows = []
    with path.open(encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                row = json.loads(line)
            except (json.JSONDecodeError, RecursionError):
                continue
            if isinstance(row, dict) and (key is None or isinstance(row.get(key), str)):
                rows.append(row)
    return rows


class Journal:
    """Append-only JSON-lines file, each row flushed and fsynced as it is written."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        # a torn last line from a kill would glue onto the next row: end it first
        if path.exists() and path.stat().st_size:
            with path.open("rb") as f:
                f.seek(-1, os.SEEK_END)
                torn = f.read(1) != b"\n"
            if torn:
                with path.open("ab") as f:
                    f.write(b"\n")
        self._f = path.open("a", encoding="utf-8")

    def append(self, row: dict[str, Any]) -> None:
        self._f.write(json.dumps({k: _clean(v) for k, v in row.items()}) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


def check_manifest(out: Path, manifest: dict[str, Any]) -> bool:
    """Write ``study.json``, or check that the one there describes the same study.

    Returns True when resuming an existing study.

    Raises
    ------
    TipplanError
        When ``out`` holds a different study (one line naming the differing setting).
    """
    path = out / MANIFEST
    if not path.exists():
        write_atomic(path, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        return False
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise TipplanError(f"{path}: unreadable study manifest ({exc}); remove the folder or "
                           "use another --out") from None
    for key in sorted(set(old) | set(manifest)):
        if old.get(key) != manifest.get(key):
            raise TipplanError(f"{out} holds another study ({key}: {old.get(key)!r} there, "
                               f"{manifest.get(key)!r} now); rerun with its settings to resume "
                               "it, or choose another --out")
    return True


def write_tables(out: Path, stem: str, rows: list[dict[str, Any]]) -> dict[str, Path]:
    """``STEM.parquet`` and ``STEM.csv`` of ``rows`` (last row per key wins), atomically."""
    import pandas as pd  # noqa: PLC0415

    df = pd.DataFrame(rows)
    key = "case_id" if stem == "results" else "patient_id"
    if len(df) and key in df:
        df = df.drop_duplicates(key, keep="last").sort_values(key).reset_index(drop=True)
    paths = {}
    tmp = out / f".{stem}.parquet.tmp"
    df.to_parquet(tmp, index=False)
    os.replace(tmp, out / f"{stem}.parquet")
    paths["parquet"] = out / f"{stem}.parquet"
    paths["csv"] = write_atomic(out / f"{stem}.csv", df.to_csv(index=False))
    return paths
