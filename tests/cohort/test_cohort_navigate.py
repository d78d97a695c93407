"""plan-tip cohort --navigate on one case with a tiny design: every tip's navigation
columns, the pre-chosen best standard tip, the report's sections and figures."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("manifold3d")
pytest.importorskip("distributed")

ARGS = ["cohort", "--patients", "1", "--seed", "5", "--paths", "ica_mca", "--navigate",
        "--nav-rolls", "2", "--nav-screen-rolls", "1", "--nav-candidates", "1",
        "--real-meshes", "none", "--workers", "1", "--nav-planned"]
TIPS = ("planned", "navplan", "C", "S", "Angled", "Hook", "J", "hand1", "hand2", "helix",
        "straight")


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("nav")
    r = subprocess.run([sys.executable, "-m", "tipplan_cli.main", *ARGS, "--out", str(out)],
                       capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stderr
    return out, r.stdout


def test_every_tip_navigated(nav_run):
    out, stdout = nav_run
    assert "cost     population:" in stdout and "navigation" in stdout
    df = pd.read_parquet(out / "results.parquet")
    assert list(df["case_id"]) == ["p0000:ica_mca"]
    r = df.iloc[0]
    assert r["status"] == "ok", r["error"]
    for k in TIPS:
        assert r[f"nav_{k}_success"] in (0.0, 1.0), k
        assert r[f"nav_{k}_window"] in (0.0, 0.5, 1.0), k
        # the first roll is the chosen torque: success there is a success in the window
        assert r[f"nav_{k}_window"] >= 0.5 * r[f"nav_{k}_success"], k
        assert r[f"nav_{k}_reach"] == float(r[f"nav_{k}_window"] > 0), k
        assert len(r[f"nav_{k}_outcomes"]) == 2, k
        assert r[f"nav_{k}_peak_contact_n"] >= r[f"nav_{k}_peak_tip_n"] >= 0.0, k
    # the straight wire: one run stands for both rolls
    assert r["nav_straight_outcomes"][0] == r["nav_straight_outcomes"][1]
    # the navigation-planned tip: plan-tip --objective navigate's choice, by name
    assert r["nav_navplan_name"].startswith("navigation-planned: ")
    assert r["nav_time_navplan_cpu_s"] > 0
    # runs: 5 standard families x 1 candidate x 1 roll, then 10 tips x 2 rolls + 1 straight
    assert r["nav_runs"] == 5 + 10 * 2 + 1
    # the best standard tip was chosen before the evaluation: most screening successes,
    # then the better fit
    fams = ["C", "S", "Angled", "Hook", "J"]
    key = {f: (r[f"nav_{f}_screen_window"], -r[f"nav_{f}_fit_rms_mm"]) for f in fams}
    assert r["nav_std_family"] == max(fams, key=key.get)
    assert r["nav_std_window"] == r[f"nav_{r['nav_std_family']}_window"]
    assert r["nav_stdbest_window"] == max(r[f"nav_{f}_window"] for f in fams)
    # the product's planner settings: free feeds and the profile's margin
    import json

    manifest = json.loads((out / "study.json").read_text())
    assert manifest["free_feeds"] is True and manifest["lumen_margin_mm"] == 0.05
    assert manifest["navigation"]["rolls"] == 2 and manifest["sides"] == "alternate"


def test_report_sections_and_figures(nav_run):
    out, _ = nav_run
    text = (out / "cohort_report.md").read_text()
    for heading in ("## Question and design", "## Result in words", "**Where the planned "
                    "tip helps**", "### Enters the target at its chosen torque",
                    "### Planned vs the best standard tip (chosen before the evaluation)",
                    "## Real anatomy", "## Shape endpoint (secondary)", "## Population"):
        assert heading in text, heading
    assert "Skipped: no real-mesh folder" in text
    for name in ("nav_success.png", "nav_windows.png", "patients.png"):
        assert (out / "figures" / name).stat().st_size > 10_000, name


def test_another_navigation_design_is_refused(nav_run, capsys):
    from tipplan_cli.main import main

    out, _ = nav_run
    args = [a if a != "2" else "3" for a in ARGS]  # --nav-rolls 3
    code = main([*args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "holds another study (navigation" in err
