"""The cohort study: anatomy-specific tips against the standard tips, on dask.distributed.

:func:`population_cases` / :func:`mesh_cases` make the cases (patient x path),
:func:`run_study` runs them on a Dask cluster with a resumable journal, and
:func:`write_report` writes ``cohort_report.md`` and its figures. Only the CLI
(``plan-tip cohort``) imports this package.
"""

from ._cases import MESHES, POPULATION, Case, PatientBundle, StudySettings, run_case
from ._report import write_report
from ._runner import (
    CONNECT_TIMEOUT_S,
    SchedulerError,
    StudyRun,
    check_scheduler_address,
    dask_client,
    finished_case_ids,
    probe_scheduler,
    run_study,
)
from ._store import check_manifest, read_jsonl, write_tables
from ._study import DEFAULT_PATHS, manifest, mesh_cases, population_cases

__all__ = [
    "CONNECT_TIMEOUT_S",
    "DEFAULT_PATHS",
    "MESHES",
    "POPULATION",
    "Case",
    "PatientBundle",
    "SchedulerError",
    "StudyRun",
    "StudySettings",
    "check_manifest",
    "check_scheduler_address",
    "dask_client",
    "finished_case_ids",
    "manifest",
    "mesh_cases",
    "population_cases",
    "probe_scheduler",
    "read_jsonl",
    "run_case",
    "run_study",
    "write_report",
    "write_tables",
]
