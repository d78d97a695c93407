"""The robustness benchmark's verdicts (benchmarks/bench_robustness.py): a case only
counts as a clean error if it was refused with one error line and nothing it must keep
changed."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location(
        "bench_robustness", REPO / "benchmarks" / "bench_robustness.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_verdicts(tmp_path):
    b = _bench()
    f = tmp_path / "keep.csv"
    f.write_text("x")
    keep = {f: b._sha(f)}
    assert b.classify_cli("ran", 2, "plan-tip plan: error: bad\n", keep) == "clean error"
    assert b.classify_cli("ran", 0, "", keep) == "wrong-but-silent"  # accepted
    assert b.classify_cli("hang", None, "", keep) == "hang"
    assert b.classify_cli("traceback", None, "Traceback ...", keep) == "traceback"
    f.write_text("changed")
    assert b.classify_cli("ran", 2, "plan-tip plan: error: bad\n", keep) == "wrong-but-silent"


def test_link_abuse_cases_are_refused(tmp_path):
    b = _bench()
    cases = dict(b.link_cases(tmp_path))
    for name in ("raw second JOB on a used wire", "unauthenticated JOB, ESTOP!, STEP",
                 "a proof replayed on a new connection", "listen on 0.0.0.0 without a secret"):
        assert b.run_link_case(cases[name], deadline_s=60) == ("clean error", ""), name


def test_frames_of_another_camera_are_refused_before_the_next_bend(tmp_path, capsys):
    import numpy as np

    from tipplan_cli.main import main

    b = _bench()
    cases = []
    b.frame_cases(tmp_path, np.random.default_rng(9),
                  lambda kind, name, args, survive=(), **extra: cases.append(
                      (name, [str(a) for a in args], extra["check"])))
    assert {n for n, _, _ in cases} >= {"every frame states sigma_mm 50",
                                        "every frame scaled by 1.05"}
    try:
        for name, args, check in cases:
            rc = main(args)
            err = capsys.readouterr().err
            assert check(rc, err) == "clean error", (name, err[-300:])
    finally:
        for listener in b.SILENT:
            listener.close()
