"""The cohort study: anatomy-specific tips against standard and hand-shaped tips, on
dask.distributed.

:func:`population_cases` / :func:`mesh_cases` make the cases (patient x path),
:func:`run_study` runs them on a Dask cluster with a resumable journal (each case: the
shape endpoint, and with a :class:`NavigationDesign` the navigation endpoint of
:mod:`cohort._navigate`), and :func:`write_report` writes ``cohort_report.md`` and its
figures. Only the CLI (``plan-tip cohort``) imports this package.
"""

from ._cases import MESHES, POPULATION, Case, PatientBundle, StudySettings, run_case
from ._navigate import TIP_KEYS, NavigationDesign
from ._report import cost_per_case, write_report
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
from ._study import (
    DEFAULT_PATHS,
    REAL_MESH_MAX_PATHS,
    SIDES,
    manifest,
    mesh_cases,
    mirrored,
    population_cases,
)

__all__ = [
    "CONNECT_TIMEOUT_S",
    "DEFAULT_PATHS",
    "MESHES",
    "POPULATION",
    "REAL_MESH_MAX_PATHS",
    "SIDES",
    "TIP_KEYS",
    "Case",
    "NavigationDesign",
    "PatientBundle",
    "SchedulerError",
    "StudyRun",
    "StudySettings",
    "check_manifest",
    "check_scheduler_address",
    "cost_per_case",
    "dask_client",
    "finished_case_ids",
    "manifest",
    "mesh_cases",
    "mirrored",
    "population_cases",
    "probe_scheduler",
    "read_jsonl",
    "run_case",
    "run_study",
    "write_report",
    "write_tables",
]
