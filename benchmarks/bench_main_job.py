"""Benchmark of the main job as a user runs it (issue 21, section 3): stage times, cold
and warm, wall and CPU.

One command::

    python benchmarks/bench_main_job.py [--repeats K]

runs, each in a fresh process through the command line (``python -m tipplan_cli.main``,
what the ``plan-tip`` script runs):

- ``plan-tip --help`` (start-up: the imports of every command module);
- the default main job ``plan-tip`` on the bundled phantom (report included);
- ``plan-tip --vessel ../shared/data/meshes/cerebral_ica_tree.stl --path port0_port1``
  (skipped, saying so, where ../shared is absent).

Cold: the first run with an empty numba cache (``NUMBA_CACHE_DIR`` a new folder: the
planner's kernel is compiled). Warm: the next ``--repeats`` runs with that cache (the
median is reported). Per run: wall and CPU (user + system) of the whole process, and of
every stage from ``--timings``; start-up = the process minus its stages (interpreter,
imports, argument parsing). Other engineers share the CPU of these machines: CPU time says
how much work a stage did when wall time is inflated by load (the machine's load average is
recorded beside the numbers). Prints a table and writes
``benchmarks/results/bench_main_job.json``.

``--repo DIR`` measures another checkout the same way (e.g. ``git archive`` of an older
commit), to compare two versions under the same load; one without ``--timings`` gives the
whole-process numbers only. The children run without ``PYTHONDONTWRITEBYTECODE``, as an
installed tool does (compiled modules cached after the first run).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from plancore.fileio import write_atomic

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "bench_main_job.json"
SHARED_MESH = REPO.parent / "shared" / "data" / "meshes" / "cerebral_ica_tree.stl"
GOAL_WALL_S = 5.0
GOAL_HELP_S = 1.0


def _env(repo: Path, **more: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPATH": str(repo), **more}


def _run(args: list[str], env: dict[str, str], timings: Path | None) -> dict:
    """One ``plan-tip ARGS`` in a fresh process: wall, CPU, exit status, stage times."""
    cmd = [sys.executable, "-m", "tipplan_cli.main", *args]
    if timings is not None:
        cmd += ["--timings", str(timings)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env,
                          cwd=env["PYTHONPATH"], check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode not in (0, 3):  # 3: planned and written, but touches the wall
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr.strip()}")
    row = {"wall_s": wall, "cpu_s": cpu, "exit": proc.returncode, "load_avg_1min":
           os.getloadavg()[0]}
    if timings is not None:
        data = json.loads(timings.read_text(encoding="utf-8"))
        row["stages"] = data["stages"]
        row["startup_wall_s"] = wall - data["total"]["wall_s"]
        row["startup_cpu_s"] = cpu - data["total"]["cpu_s"]
    return row


def _case(name: str, args: list[str], repeats: int, tmp: Path, repo: Path,
          stages: bool) -> dict:
    """Cold (empty numba cache) then ``repeats`` warm runs of one main job."""
    cache = tmp / f"numba-{name}"
    cache.mkdir()
    env = _env(repo, NUMBA_CACHE_DIR=str(cache))
    out = tmp / f"out-{name}"
    runs = []
    for k in range(repeats + 1):
        timings = tmp / f"timings-{name}-{k}.json" if stages else None
        runs.append(_run([*args, "--out", str(out)], env, timings))
        print(f"  {name}: {'cold' if k == 0 else f'warm {k}'} {runs[-1]['wall_s']:.2f} s wall, "
              f"{runs[-1]['cpu_s']:.2f} s CPU", file=sys.stderr)
    return {"args": args, "cold": runs[0], "warm_runs": runs[1:], "warm": _median(runs[1:])}


def _median(runs: list[dict]) -> dict:
    """Per-quantity median over runs (stages too)."""
    out = {k: statistics.median(r[k] for r in runs) for k in runs[0] if k.endswith("_s")
           or k == "load_avg_1min"}
    if "stages" in runs[0]:
        out["stages"] = {s: {q: statistics.median(r["stages"][s][q] for r in runs)
                             for q in ("wall_s", "cpu_s")} for s in runs[0]["stages"]}
    return out


def _table(cases: dict) -> str:
    cols = [(name, part) for name in cases for part in ("cold", "warm")]
    stages: list[str] = []
    for name in cases:
        for s in cases[name]["cold"].get("stages", {}):
            if s not in stages:
                stages.append(s)
    head = ["stage"] + [f"{n} {p}" for n, p in cols]
    rows = []
    if stages:
        rows.append(["start-up (imports)"] + [
            f"{cases[n][p]['startup_wall_s']:.2f} / {cases[n][p]['startup_cpu_s']:.2f}"
            for n, p in cols])
    for s in stages:
        rows.append([s] + [
            (f"{cases[n][p]['stages'][s]['wall_s']:.2f} / {cases[n][p]['stages'][s]['cpu_s']:.2f}"
             if s in cases[n][p]["stages"] else "-") for n, p in cols])
    rows.append(["whole process"] + [f"{cases[n][p]['wall_s']:.2f} / {cases[n][p]['cpu_s']:.2f}"
                                     for n, p in cols])
    rows.append(["load average (1 min)"] + [f"{cases[n][p]['load_avg_1min']:.1f}"
                                            for n, p in cols])
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                       for i, (c, w) in enumerate(zip(r, widths, strict=True)))
             for r in [head, *rows]]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3, metavar="K",
                    help="warm runs per case after the cold one (default 3; median)")
    ap.add_argument("--repo", type=Path, default=REPO, metavar="DIR",
                    help="the checkout to measure (default this one)")
    ap.add_argument("--cases", nargs="+", choices=("phantom", "ica_tree"),
                    default=["phantom", "ica_tree"], help="which main jobs (default both)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    repo = args.repo.resolve()
    stages = "--timings" in (repo / "tipplan_cli" / "commands" / "plan.py").read_text(
        encoding="utf-8")
    res: dict = {"meta": {"python": platform.python_version(), "cpus": os.cpu_count(),
                          "machine": platform.machine(),
                          "command": f"python benchmarks/bench_main_job.py --repeats "
                                     f"{args.repeats}" + ("" if repo == REPO
                                                          else f" --repo {repo}")
                                     + f" --cases {' '.join(args.cases)}",
                          "repo": str(repo),
                          "goal": f"warm main job <= {GOAL_WALL_S:g} s wall on an idle "
                                  f"2-core machine; plan-tip --help < {GOAL_HELP_S:g} s"}}
    helps = [_run(["--help"], _env(repo), None) for _ in range(args.repeats + 1)]
    res["help"] = {"runs": helps, "wall_s": statistics.median(r["wall_s"] for r in helps),
                   "cpu_s": statistics.median(r["cpu_s"] for r in helps)}
    cases = {}
    with tempfile.TemporaryDirectory(prefix="bench_main_job_") as tmp:
        if "phantom" in args.cases:
            cases["phantom"] = _case("phantom", [], args.repeats, Path(tmp), repo, stages)
        if "ica_tree" not in args.cases:
            pass
        elif SHARED_MESH.is_file():
            cases["ica_tree"] = _case("ica_tree", ["--vessel", str(SHARED_MESH), "--path",
                                                   "port0_port1"], args.repeats, Path(tmp),
                                      repo, stages)
        else:
            print(f"bench_main_job: {SHARED_MESH} not found (../shared absent): the "
                  "cerebral_ica_tree case is skipped", file=sys.stderr)
            res["skipped"] = f"cerebral_ica_tree: {SHARED_MESH} not found"
    res["cases"] = cases
    print("plan-tip main job: seconds wall / CPU per stage (cold: empty numba cache; warm: "
          f"median of {args.repeats})")
    print(_table(cases))
    print(f"\nplan-tip --help: {res['help']['wall_s']:.2f} s wall, {res['help']['cpu_s']:.2f} "
          f"s CPU (median of {len(helps)}; goal < {GOAL_HELP_S:g} s)")
    for name, case in cases.items():
        w = case["warm"]
        print(f"{name} warm: {w['wall_s']:.2f} s wall, {w['cpu_s']:.2f} s CPU (goal <= "
              f"{GOAL_WALL_S:g} s wall on an idle machine; load average "
              f"{w['load_avg_1min']:.1f} on {os.cpu_count()} CPUs during the runs)")
    out = RESULTS if repo == REPO else RESULTS.with_name(f"bench_main_job_{repo.name}.json")
    write_atomic(out, json.dumps(res, indent=2) + "\n")
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
