"""One planned phantom run whose output folder the report tests read."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def phantom_outputs(tmp_path_factory):
    """(PipelineResult, output folder) of ica_pcom on the bundled phantom."""
    from plancore import Wire
    from robot import load_profile
    from tipplan_cli import pipeline

    profile = load_profile()
    result = pipeline.plan_from_vessel(
        None, "ica_pcom", profile=profile, calibration=profile.calibration(),
        limits=profile.hardware_limits(), wire=Wire(), progress=False)
    out = tmp_path_factory.mktemp("report")
    pipeline.write_outputs(result, out)
    return result, out
