"""Navigation speed and results: field build, one insertion, sweeps, the paper's claim.

Sections (each a table; everything also in ``benchmarks/results/bench_navigation.json``):

1. the distance field per patient mesh (CPU and wall seconds, voxels, memory): the phantom,
   and with ../shared the cerebral ICA tree and the two IntrA patients;
2. one insertion from the petrous ICA to the PComm of the phantom (the planned tip at its
   roll): CPU and wall seconds, mm fed, Newton iterations;
3. the 12-roll sweep of one tip on 2 worker processes (wall, CPU);
4. 10 tips x 12 rolls from a catheter in the distal ICA (wall, CPU);
5. the comparison table of ``plan-tip navigate`` for ica_pcom and ica-r_pcom-r from the
   petrous ICA, and the paper's in-vitro claim (its +45 deg helix from the petrous ICA of
   the right side avoids the MCA and enters the PComm for some rolls);
6. the cross-check against MuJoCo (``benchmarks/bench_crosscheck.py``), when importable.

    python benchmarks/bench_navigation.py [--quick]   # --quick: sections 1-3 only
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import anatomy
import navigation
import robot
from plancore.planner import plan_tip
from plancore.standard_tips import place_catalogue, standard_catalogue

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "meshes"
OUT = ROOT / "benchmarks" / "results" / "bench_navigation.json"


def _clock() -> tuple[float, float]:
    return time.process_time(), time.perf_counter()


def _since(t0: tuple[float, float]) -> dict:
    return {"cpu_s": round(time.process_time() - t0[0], 2),
            "wall_s": round(time.perf_counter() - t0[1], 2)}


def _plan(target, profile):
    lumen = anatomy.lumen_for_target(target, profile.wire_diameter_mm,
                                     profile.clearance_margin_mm)
    return plan_tip(target.base_frame_points, calibration=profile.calibration(),
                    limits=profile.hardware_limits(), lumen=lumen, free_feeds=True)


def section_fields() -> list[dict]:
    cases = [("phantom", None, "ica_pcom", None)]
    if SHARED.is_dir():
        cases += [("cerebral_ica_tree", SHARED / "cerebral_ica_tree.stl", "port0_port1", None),
                  ("intra_an208", SHARED / "intra_an208_arteries.stl", "ica_pcom", None),
                  ("intra_an193", SHARED / "intra_an193_arteries.stl", "ica_pcom", None)]
    rows = []
    for name, mesh, path, start in cases:
        try:
            target = anatomy.target_from_vessel(mesh, path=path, progress=False)
            for source in ("mesh", "centerlines"):
                sc = navigation.scene_from_target(target, start=start, field_source=source)
                st = sc.field.stats
                rows.append({"mesh": name, "path": path, "field": source,
                             "faces": int(len(target.vessel.faces)),
                             "reach_mm": round(sc.reach_mm, 1), "voxels": st["voxels_computed"],
                             "megabytes": st["megabytes"], "cpu_s": st["cpu_s"],
                             "wall_s": st["wall_s"]})
        except Exception as exc:  # noqa: BLE001 - a benchmark row reports any failure
            rows.append({"mesh": name, "path": path, "error": str(exc)})
    print("\n1. distance field per patient (from the path's start, reach = route + 30 mm)")
    print(f"  {'mesh':<18} {'path':<12} {'field':<12} {'faces':>7} {'voxels':>9} {'MB':>6} "
          f"{'CPU s':>6} {'wall s':>7}")
    for r in rows:
        if "error" in r:
            print(f"  {r['mesh']:<18} {r['path']:<12} error: {r['error']}")
            continue
        print(f"  {r['mesh']:<18} {r['path']:<12} {r['field']:<12} {r['faces']:7d} "
              f"{r['voxels']:9d} {r['megabytes']:6.1f} {r['cpu_s']:6.2f} {r['wall_s']:7.2f}")
    return rows


def section_one_insertion(target, profile, plan, scene) -> dict:
    mech = profile.wire_mechanics()
    navigation.push_run(navigation.y_bifurcation(), np.array([[0, 0, 0], [0, 0, 20.0]]),
                        mech, 0.0)  # compiles / loads the numba kernels outside the clock
    t0 = _clock()
    run = navigation.push_run(scene, plan.predicted_points_mm, mech, plan.global_roll_rad)
    row = {"outcome": run.outcome, "detail": run.detail, "fed_mm": run.inserted_mm,
           **_since(t0), **run.stats, "cpu_s_per_mm": round(run.cpu_s / run.inserted_mm, 4)}
    print("\n2. one insertion from the petrous ICA (planned tip at its roll), phantom ica_pcom")
    print(f"  {row['outcome']} ({row['detail']}); fed {row['fed_mm']:.1f} mm; "
          f"CPU {row['cpu_s']:.2f} s, wall {row['wall_s']:.2f} s "
          f"({row['cpu_s_per_mm']:.3f} CPU s per mm); {row['newton_iterations']} Newton "
          f"iterations over {row['steps']} steps")
    return row


def section_sweep(profile, plan, scene, jobs: int) -> dict:
    t0 = _clock()
    sw = navigation.roll_sweep(scene, plan.predicted_points_mm, profile.wire_mechanics(),
                               12, "planned", jobs=jobs)
    row = {"jobs": jobs, **_since(t0), "run_cpu_s": round(sw.cpu_s, 2),
           "window": sw.window.to_dict()}
    print(f"\n3. 12-roll sweep of the planned tip on {jobs} processes: wall {row['wall_s']:.1f} s, "
          f"CPU of the runs {row['run_cpu_s']:.1f} s; window "
          f"{100 * sw.window.fraction:.0f}% {sw.window.arcs_deg()}")
    return row


def _ten_tips(target, profile, plan) -> list:
    wire = plan.wire
    cal, lim = profile.calibration(), profile.hardware_limits()
    tips = navigation.comparison_tips(target.base_frame_points, wire, cal, lim,
                                      navigation.planned_tip(plan.predicted_points_mm,
                                                             plan.global_roll_rad,
                                                             plan.errors.rms))
    placed = place_catalogue(standard_catalogue(wire, cal, lim), target.base_frame_points)
    for fam in ("45deg", "90deg"):
        best = next(p for p in placed if p.tip.family == fam)
        tips.append(navigation.CandidateTip(f"{fam} ({best.tip.size})", best.tip.dense, fam))
    return tips[:10]


def section_catheter(target, profile, plan, jobs: int) -> dict:
    scene = navigation.scene_from_target(target, start="catheter")
    tips = _ten_tips(target, profile, plan)
    t0 = _clock()
    study = navigation.navigate_tips(scene, tips, profile.wire_mechanics(), 12, jobs,
                                     progress=False)
    row = {"tips": len(tips), **_since(t0), "run_cpu_s": round(study.cpu_s, 2),
           "table": study.table_rows()}
    print(f"\n4. {len(tips)} tips x 12 rolls from a catheter in the distal ICA "
          f"({scene.insertion['arc_mm']:.0f} mm along the path): wall {row['wall_s']:.1f} s, "
          f"CPU of the runs {row['run_cpu_s']:.1f} s on {jobs} processes")
    _print_table(study)
    return row


def _print_table(study) -> None:
    from tipplan_cli.commands.navigate import table_text  # the same table as the CLI

    print("\n".join("  " + line for line in table_text(study).splitlines()))


def section_comparison(profile, jobs: int, start: str | None) -> dict:
    out = {}
    for path in ("ica_pcom", "ica-r_pcom-r"):
        target = anatomy.target_from_vessel(None, path=path, progress=False)
        plan = _plan(target, profile)
        t0 = _clock()
        study = navigation.study_for_target(
            target, navigation.planned_tip(plan.predicted_points_mm, plan.global_roll_rad,
                                           plan.errors.rms),
            wire=plan.wire, calibration=profile.calibration(),
            limits=profile.hardware_limits(), mechanics=profile.wire_mechanics(),
            start=start, jobs=jobs, progress=False)
        out[path] = {**_since(t0), "start": start or "path-start",
                     "table": study.table_rows()}
        print(f"\n5. plan-tip navigate --path {path}"
              + (f" --from {start}" if start else "")
              + f" ({len(study.tips)} tips x 12 rolls, wall {out[path]['wall_s']:.0f} s)")
        _print_table(study)
    return out


def section_paper_claim(profile, jobs: int) -> dict:
    """The paper's in-vitro demonstration: its +45 deg helix pushed from the petrous ICA of
    the right side avoids the MCA and enters the PComm for some rolls."""
    target = anatomy.target_from_vessel(None, path="ica-r_pcom-r", progress=False)
    plan = _plan(target, profile)
    scene = navigation.scene_from_target(target)
    helix = navigation.comparison_tips(target.base_frame_points, plan.wire,
                                       profile.calibration(), profile.hardware_limits(),
                                       None, ("helix",))[0]
    t0 = _clock()
    sw = navigation.roll_sweep(scene, helix.points, profile.wire_mechanics(), 12, helix.name,
                               jobs=jobs)
    mca = sum(r.outcome == "wrong_branch" and "mca" in r.branch for r in sw.runs)
    row = {**_since(t0), "window": sw.window.to_dict(), "into_mca_rolls": int(mca),
           "outcomes": [r.outcome + (f" ({r.branch})" if r.outcome == "wrong_branch" else "")
                        for r in sw.runs], "agrees": bool(sw.window.fraction > 0)}
    print(f"\n5b. the paper's claim, ica-r_pcom-r from the petrous ICA: helix +45 deg window "
          f"{100 * sw.window.fraction:.0f}% {sw.window.arcs_deg()}, into the MCA at {mca} of "
          f"12 rolls -> {'agrees' if row['agrees'] else 'does not agree'}; outcomes "
          f"{row['outcomes']}")
    return row


def section_crosscheck() -> dict | None:
    try:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        import bench_crosscheck  # noqa: PLC0415
    except ImportError as exc:
        print(f"\n6. cross-check: not run ({exc})")
        return None
    print("\n6. cross-check against MuJoCo flex (benchmarks/bench_crosscheck.py)")
    return bench_crosscheck.main([]) if hasattr(bench_crosscheck, "main") else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="sections 1-3 only")
    ap.add_argument("--sections", default="1,2,3,4,5,6",
                    help="comma-separated section numbers to run (default all)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--start", default="catheter",
                    help="insertion point of the comparison tables (default catheter)")
    args = ap.parse_args(argv)
    profile = robot.load_profile()
    want = {int(x) for x in args.sections.split(",")} & ({1, 2, 3} if args.quick else set(
        range(1, 7)))
    out = OUT.with_name(f"bench_navigation_{'_'.join(map(str, sorted(want)))}.json") \
        if want != set(range(1, 7)) else OUT
    results: dict = {"machine_cpus": navigation._sweep.default_jobs()}
    if 1 in want:
        results["fields"] = section_fields()
    if want & {2, 3, 4}:
        target = anatomy.target_from_vessel(None, path="ica_pcom", progress=False)
        plan = _plan(target, profile)
        scene = navigation.scene_from_target(target)
    if 2 in want:
        results["one_insertion"] = section_one_insertion(target, profile, plan, scene)
    if 3 in want:
        results["sweep"] = section_sweep(profile, plan, scene, args.jobs)
    if 4 in want:
        results["catheter_10_tips"] = section_catheter(target, profile, plan, args.jobs)
    if 5 in want:
        results["paper_claim"] = section_paper_claim(profile, args.jobs)
        results["comparison"] = section_comparison(profile, args.jobs, args.start)
    if 6 in want:
        results["crosscheck"] = section_crosscheck()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1, default=str) + "\n", encoding="utf-8")
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
