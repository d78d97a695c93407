"""Label maps in: how close a segmentation's tip target comes to the mesh's.

The bundled phantom is voxelised (the tests' column-winding voxeliser) on grids of
0.2 x 0.2 x 0.25 mm with several orientations and offsets, saved as NIfTI, read back by
``plan-tip``'s reader (marching cubes on the lightly smoothed mask, decimation) and
planned on ica_pcom with the phantom's landmarks; the target is compared with the one
from the phantom's mesh at equal arc length (mean and max distance, mm). The issue's goal
is a mean under 0.1 mm.

    python benchmarks/bench_labelmaps.py [--cases 5]

Prints a table and writes benchmarks/results/bench_labelmaps.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import nibabel as nib
import numpy as np

import anatomy
from anatomy.mesh import load_vessel
from anatomy.phantom import bundled_mesh_path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "anatomy"))
from voxelize import oblique_grid, voxelize  # noqa: E402

SPACING_MM = (0.2, 0.2, 0.25)


def equal_arc(points: np.ndarray, n: int = 81) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, points[:, k]) for k in range(3)], axis=1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=5)
    ap.add_argument("--seed", type=int, default=12)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    vessel = load_vessel(bundled_mesh_path(), coords="ras")
    vc, fc, _ = vessel.capped()
    ref = anatomy.target_from_vessel(None, "ica_pcom", progress=False)
    rows = []
    print(f"{'case':>4} {'angles deg':>22} {'margin':>6} {'faces':>7} {'mean mm':>8} "
          f"{'max mm':>7} {'time s':>6}")
    with tempfile.TemporaryDirectory() as tmp:
        seg = Path(tmp) / "cow.nii.gz"
        (Path(tmp) / "cow.mrk.json").write_text(
            bundled_mesh_path().with_suffix(".mrk.json").read_text())
        for case in range(args.cases):
            angles = tuple(float(a) for a in (rng.uniform(-30, 30, 3) if case else (12, -8, 20)))
            margin = float(rng.uniform(1.0, 2.0)) if case else 1.5
            A, shape = oblique_grid(vc.min(axis=0), vc.max(axis=0), SPACING_MM, angles, margin)
            mask = voxelize(vc, fc, A, shape)
            img = nib.Nifti1Image(mask.astype(np.uint8), A)
            img.set_qform(A, code=1)
            img.set_sform(A, code=1)
            nib.save(img, str(seg))
            t0 = time.perf_counter()
            t = anatomy.target_from_vessel(seg, "ica_pcom", progress=False)
            dt = time.perf_counter() - t0
            err = np.linalg.norm(equal_arc(t.patient_points) - equal_arc(ref.patient_points),
                                 axis=1)
            rows.append({"angles_deg": angles, "margin_mm": margin, "faces": len(t.vessel.faces),
                         "mean_mm": float(err.mean()), "max_mm": float(err.max()),
                         "time_s": dt})
            a = ", ".join(f"{x:.1f}" for x in angles)
            print(f"{case:>4} {a:>22} {margin:>6.2f} {len(t.vessel.faces):>7} "
                  f"{err.mean():>8.3f} {err.max():>7.3f} {dt:>6.1f}")
    means = [r["mean_mm"] for r in rows]
    print(f"mean over cases {np.mean(means):.3f} mm, worst case {np.max(means):.3f} mm "
          f"(goal < 0.1 mm)")
    out = Path(__file__).resolve().parent / "results" / "bench_labelmaps.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps({"spacing_mm": SPACING_MM, "cases": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
