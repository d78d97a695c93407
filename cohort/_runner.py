"""Run the study on dask.distributed: one task per patient (its mesh), one per patient x path.

The same code path serves a local cluster (default: ``LocalCluster`` of single-threaded
worker processes on this machine) and an existing cluster (``scheduler="tcp://HOST:PORT"``;
its workers need ``tipplan`` installed and, for ``--meshes``, the mesh files at the same
paths). Results are journalled as each case arrives; cases already in the journal are not
submitted again, so an interrupted study resumes where it stopped.
"""

from __future__ import annotations

import asyncio
import logging
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from plancore import TipplanError

from ._cases import (
    POPULATION,
    Case,
    PatientBundle,
    StudySettings,
    build_mesh_patient,
    build_population_patient,
    error_line,
)
from ._cases import run_case as _run_case
from ._store import CASES, PATIENTS, Journal, read_jsonl, write_tables

FLUSH_EVERY_S = 10.0
# how long a scheduler may take to answer a new connection (its handshake), s
CONNECT_TIMEOUT_S = 30.0
_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


class SchedulerError(TipplanError):
    """A ``--scheduler`` address is malformed, unreachable or does not answer."""


def check_scheduler_address(address: str) -> str:
    """``address`` if it is ``SCHEME://HOST:PORT`` (tcp, tls, ws, wss, ucx; an IPv6 host in
    brackets) or ``inproc://..``.

    Raises
    ------
    SchedulerError
        Naming what is missing (the scheme, the host, a port number 1..65535).
    """
    text = str(address).strip()
    hint = "give tcp://HOST:PORT (a Dask scheduler listens on port 8786 by default)"
    scheme, sep, rest = text.partition("://")
    if not sep or (scheme not in _SCHEMES and scheme != "inproc"):
        raise SchedulerError(f"--scheduler {address!r} is not a scheduler address; {hint}")
    if scheme == "inproc":
        return text
    if rest.startswith("["):  # [IPv6]:PORT
        host, _, tail = rest[1:].partition("]")
        colon, port = tail[:1], tail[1:]
    else:
        host, colon, port = rest.rpartition(":")
        if not colon:
            host = rest
    if not host or "/" in rest:
        raise SchedulerError(f"--scheduler {address!r} is not SCHEME://HOST:PORT; {hint}")
    if colon != ":":
        raise SchedulerError(f"--scheduler {address!r} has no port; {hint}")
    if not (port.isdigit() and 1 <= int(port) <= 65535):
        raise SchedulerError(f"--scheduler {address!r}: port {port!r} is not a number in "
                             f"1..65535; {hint}")
    return text


def probe_scheduler(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Connect to ``address`` and complete the Dask handshake within ``timeout_s`` seconds.

    ``distributed.Client`` waits without bound for a listener that accepts the connection
    and never speaks; this bounds that wait before a client is made.

    Raises
    ------
    SchedulerError
        Unreachable, refused, or no handshake within ``timeout_s``.
    """
    from distributed.comm import connect  # noqa: PLC0415
    from distributed.security import Security  # noqa: PLC0415

    async def handshake() -> None:
        # the TLS settings of the Dask configuration, as distributed.Client uses them
        args = Security().get_connection_args("client")
        comm = await connect(address, timeout=timeout_s, **args)
        await comm.close()

    try:
        asyncio.run(asyncio.wait_for(handshake(), timeout_s))
    except TimeoutError:
        raise SchedulerError(f"--scheduler {address}: no Dask handshake within "
                             f"{timeout_s:g} s (something accepted the connection but did "
                             "not answer, or nothing listens); check the address and that "
                             "'dask scheduler' runs there (--connect-timeout S waits longer)"
                             ) from None
    except (OSError, ValueError, TypeError) as exc:  # TypeError: tls:// without TLS set up
        reason = " ".join(str(exc).split())[:200]
        raise SchedulerError(f"--scheduler {address}: cannot connect ({reason}); check the "
                             "address, the Dask configuration for its protocol, and that "
                             "'dask scheduler' runs there") from None


@dataclass
class StudyRun:
    """What one invocation did.

    cases_total : cases in the study; cases_before : already in the journal (not rerun)
    cases_run : computed by this invocation; failed : failed rows among them
    wall_s : wall time of the distributed part, s; workers : Dask workers used
    """

    cases_total: int
    cases_before: int
    cases_run: int
    failed: int
    wall_s: float
    workers: int
    scheduler: str

    @property
    def cases_per_minute(self) -> float:
        return 60.0 * self.cases_run / self.wall_s if self.wall_s > 0 else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {"cases_total": self.cases_total, "cases_before": self.cases_before,
                "cases_run": self.cases_run, "failed": self.failed,
                "wall_s": round(self.wall_s, 3), "workers": self.workers,
                "cases_per_minute": round(self.cases_per_minute, 3),
                "scheduler": self.scheduler}


def patient_row(bundle: PatientBundle) -> dict[str, Any]:
    """The parameter row of a built patient (a tiny task, so the mesh stays on the worker)."""
    error = {"error": bundle.error} if bundle.error else {}
    return {**bundle.row, **{f"mesh_{k}": v for k, v in bundle.checks.items()}, **error}


@contextmanager
def dask_client(scheduler: str | None, workers: int,
                connect_timeout_s: float = CONNECT_TIMEOUT_S) -> Iterator[Any]:
    """A ``distributed.Client``: on ``scheduler`` (which must answer within
    ``connect_timeout_s`` s, :func:`probe_scheduler`), or on a new local cluster of
    ``workers`` single-threaded worker processes (closed on exit)."""
    from distributed import Client, LocalCluster  # noqa: PLC0415

    if scheduler:
        probe_scheduler(check_scheduler_address(scheduler), connect_timeout_s)
        with Client(scheduler, timeout=connect_timeout_s) as client:
            yield client
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


def finished_case_ids(out: Path, retry_failed: bool = False) -> set[str]:
    """Cases in the journal (failed ones too, unless ``retry_failed``)."""
    return {r["case_id"] for r in read_jsonl(out / CASES, "case_id")
            if r.get("status") == "ok" or not retry_failed}


def _failed_row(case: Case, exc: BaseException) -> dict[str, Any]:
    return {"case_id": case.case_id, "source": case.source, "patient_id": case.patient_id,
            "patient_index": case.patient_index, "path": case.path,
            "path_type": case.path_type, "side": case.side, "status": "failed",
            "error": error_line(exc)}


def _progress_bar(total: int, initial: int, enabled: bool) -> Any:
    from tqdm import tqdm  # noqa: PLC0415

    return tqdm(total=total, initial=initial, desc="cohort", unit="case", file=sys.stderr,
                disable=not enabled, dynamic_ncols=True)


def run_study(cases: list[Case], settings: StudySettings, out: Path, *,
              scheduler: str | None = None, workers: int = 2, progress: bool = True,
              retry_failed: bool = False,
              connect_timeout_s: float = CONNECT_TIMEOUT_S) -> StudyRun:
    """Run every case not yet in ``out``'s journal; journal and tabulate as they arrive.

    Parameters
    ----------
    cases : the whole study (finished ones are skipped)
    settings : wire, calibration, limits, seed
    out : the study folder (``study.json`` already checked)
    scheduler : ``tcp://HOST:PORT`` of an existing cluster; None = a local cluster
    workers : local cluster size (ignored with ``scheduler``)
    progress : a progress bar on stderr
    retry_failed : submit failed cases again
    connect_timeout_s : how long ``scheduler`` may take to answer, s
    """
    from distributed import as_completed  # noqa: PLC0415

    done = finished_case_ids(out, retry_failed)
    pending = [c for c in cases if c.case_id not in done]
    before = len(cases) - len(pending)
    groups: dict[str, list[Case]] = {}
    for c in pending:
        groups.setdefault(c.patient_id, []).append(c)
    results = {r["case_id"]: r for r in read_jsonl(out / CASES, "case_id")}
    patients = {r["patient_id"]: r for r in read_jsonl(out / PATIENTS, "patient_id")}
    cases_j, patients_j = Journal(out / CASES), Journal(out / PATIENTS)
    failed = ran = 0
    t0 = time.perf_counter()
    n_workers = 0
    bar = _progress_bar(len(cases), before, progress)
    try:
        with dask_client(scheduler, workers, connect_timeout_s) as client:
            if not scheduler:
                client.wait_for_workers(workers, timeout=120)
            n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
            t0 = time.perf_counter()
            queue = iter(groups.items())
            # patients in flight: enough to keep every worker busy, few enough that the
            # meshes held in worker memory stay bounded
            window = max(2, 2 * max(n_workers, 1))
            ac = as_completed()
            what: dict[Any, tuple[str, Any]] = {}
            open_patients: dict[str, list[Any]] = {}

            def submit_next() -> bool:
                try:
                    pid, group = next(queue)
                except StopIteration:
                    return False
                first = group[0]
                if first.source == POPULATION:
                    bundle = client.submit(build_population_patient, settings.seed,
                                           first.patient_index, first.path, pure=False)
                else:
                    bundle = client.submit(build_mesh_patient, first, pure=False)
                rowf = client.submit(patient_row, bundle, pure=False)
                what[rowf] = ("patient", pid)
                ac.add(rowf)
                futs = [client.submit(_run_case, c, settings, bundle, pure=False)
                        for c in group]
                for f, c in zip(futs, group, strict=True):
                    what[f] = ("case", c)
                    ac.add(f)
                open_patients[pid] = [bundle, len(group)]
                return True

            for _ in range(window):
                if not submit_next():
                    break
            last_flush = time.perf_counter()
            for fut in ac:
                kind, item = what.pop(fut)
                if kind == "patient":
                    try:
                        prow = fut.result()
                    except Exception as exc:  # noqa: BLE001 - recorded, cases fail with it
                        prow = {"patient_id": item, "error": error_line(exc)}
                    patients[item] = prow
                    patients_j.append(prow)
                    continue
                try:
                    row = fut.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker, a failed patient
                    row = _failed_row(item, exc)
                ran += 1
                failed += row.get("status") != "ok"
                results[row["case_id"]] = row
                cases_j.append(row)
                bar.update(1)
                slot = open_patients[item.patient_id]
                slot[1] -= 1
                if slot[1] == 0:  # its mesh may go
                    del open_patients[item.patient_id]
                    submit_next()
                if time.perf_counter() - last_flush > FLUSH_EVERY_S:
                    write_tables(out, "results", list(results.values()))
                    last_flush = time.perf_counter()
    finally:
        wall = time.perf_counter() - t0
        bar.close()
        cases_j.close()
        patients_j.close()
        if results:
            write_tables(out, "results", list(results.values()))
        if patients:
            write_tables(out, "patients", list(patients.values()))
    return StudyRun(len(cases), before, ran, failed, wall, n_workers,
                    scheduler or f"local cluster, {workers} worker process(es)")
