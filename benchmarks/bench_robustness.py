"""Benchmark: a seeded corpus of bad inputs of every kind, each bounded in time.

One command::

    python benchmarks/bench_robustness.py            # the whole corpus (a few minutes)
    python benchmarks/bench_robustness.py --quick    # a smaller seeded sample

Kinds of case (issue 9):

- ``files``: malformed meshes (random bytes, truncated, empty, a folder, NaN), point
  targets (text, NaN, one point, metres), landmarks (deep nesting, wrong types);
- ``plans``: a good sealed plan edited and re-sealed with the README's checksum recipe
  (segment counts, feed sums, huge rolls, numbers as text, booleans, missing and
  mistyped fields, deep nesting, a penetrating fit check), through ``send --dry-run``
  and ``export``;
- ``cli``: out-of-range command-line values (calibrate, seeds, tip length, theta, ...);
- ``outdir``: output-folder cases (--out a file, /, under a file, the run's own input
  inside --out, a user's file at an output name, export --out onto the plan or a
  folder); the files that must survive are hashed before and after;
- ``link``: link abuse on 127.0.0.1 against the virtual robot over TCP (a second host
  during a job, a second job on a used wire, wrong or missing secret, unauthenticated
  ESTOP! and JOB, a replayed proof, garbage floods, oversize lines, 10,000 JOB frames,
  idle clients); checked on the robot itself (pinches applied, job started, state).

Kinds added by issue 22 (surfaces added since issue 9):

- ``labelmaps``: NIfTI/NRRD label maps that cannot be a vessel (one voxel, a line of
  voxels, RGB/24-bit, NaN, 1e300, fractional, complex, empty, 4-D, singular affine, two
  labels and no --label, truncated, random bytes), through ``plan-tip`` and ``ports``;
- ``selfplans``: a real ``plan-tip --path ica_mca`` plan whose stored-twice fields are
  edited apart (rolls_deg vs rolls_rad, feeds report vs commands, segment counts,
  predicted shape, errors, fit check and lumen verdicts, ...) and re-sealed;
- ``values``: ``bench`` and ``calibrate`` values that cannot be meant (--jobs 1000000 must
  be clamped saying so, absurd --camera-sigma, --wires, --seeds, chord spreads and
  trials, options of another mode, a missing --meshes folder, --out a file);
- ``cohort``: ``plan-tip cohort`` options (seed, scheduler addresses, a loopback listener
  that accepts and never speaks, --out a file, unknown path names, 10^9 patients, a
  broken mesh whose failed row must be one line naming the file);
- ``secrets``: shared-secret files and variables (missing, a folder, readable by others,
  empty, short) for ``send`` and ``firmware-sim``;
- ``frames``: closed-loop camera frames that cannot be of this wire or this camera
  (stating a noise of 50 mm or 1e-4 mm, scaled by 1.05 or 0.95, in cm), refused or
  stopped before the next bend (:func:`frame_cases`).

Every CLI case runs in a worker process through ``plan-tip``'s ``main`` with its own
deadline (a case over it is a *hang*; the worker is killed and restarted); the few that
start processes of their own (a Dask cluster, a process pool) run as a subprocess with
the same deadline. Each case is classified: *clean* (refused, one line on stderr,
non-zero exit, nothing unsafe happened; or, for a case that says so, bounded with one
line saying so), *traceback*, *hang*, or *wrong-but-silent* (accepted, or something
unsafe happened: a user file changed, a pinch applied, a job started). Prints the table
and writes benchmarks/results/bench_robustness.json.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import hashlib
import io
import json
import multiprocessing as mp
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
KINDS = ("files", "labelmaps", "plans", "selfplans", "cli", "values", "cohort", "secrets",
         "frames", "outdir", "link")
CASE_DEADLINE_S = 90.0
SECRET = b"bench-robustness-secret-0123456789"


# -- the worker: runs plan-tip's main on one argument list at a time ----------------------

def _worker(conn) -> None:
    from tipplan_cli.main import main

    while True:
        msg = conn.recv()
        if msg is None:
            return
        args, cwd, env = msg
        out, err = io.StringIO(), io.StringIO()
        rc: int | None
        tb = ""
        try:
            with contextlib.chdir(cwd), contextlib.redirect_stdout(out), \
                    contextlib.redirect_stderr(err), _environ(env):
                rc = main(args)
        except SystemExit as exc:  # argparse
            rc = exc.code if isinstance(exc.code, int) else 2
        except BaseException:  # noqa: BLE001 - the benchmark counts what escapes main
            rc, tb = None, traceback.format_exc()
        conn.send((rc, err.getvalue()[-4000:], tb[-4000:]))


@contextlib.contextmanager
def _environ(env: dict[str, str]):
    """os.environ with ``env`` set, restored afterwards."""
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_subprocess(args: list[str], cwd: Path, deadline_s: float = CASE_DEADLINE_S,
                   env: dict[str, str] | None = None) -> tuple[str, int | None, str, float]:
    """One case as ``python -m tipplan_cli.main ARGS`` (for cases that start processes)."""
    t0 = time.perf_counter()
    try:
        r = subprocess.run([sys.executable, "-m", "tipplan_cli.main", *args], cwd=cwd,
                           capture_output=True, text=True, timeout=deadline_s,
                           env={**os.environ, **(env or {})})
    except subprocess.TimeoutExpired:
        return "hang", None, "", time.perf_counter() - t0
    dt = time.perf_counter() - t0
    status = "traceback" if "Traceback" in r.stderr else "ran"
    return status, r.returncode, r.stderr[-4000:], dt


class Runner:
    """A worker process with a deadline per case (killed and restarted on a hang)."""

    def __init__(self) -> None:
        self._start()

    def _start(self) -> None:
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child,), daemon=True)
        self.proc.start()

    def run(self, args: list[str], cwd: Path, deadline_s: float = CASE_DEADLINE_S,
            env: dict[str, str] | None = None) -> tuple[str, int | None, str, float]:
        t0 = time.perf_counter()
        self.conn.send((args, str(cwd), env or {}))
        if not self.conn.poll(deadline_s):
            self.proc.kill()
            self.proc.join()
            self._start()
            return "hang", None, "", time.perf_counter() - t0
        rc, err, tb = self.conn.recv()
        dt = time.perf_counter() - t0
        if tb or "Traceback" in err:
            return "traceback", rc, tb or err, dt
        return "ran", rc, err, dt

    def close(self) -> None:
        with contextlib.suppress(OSError, BrokenPipeError):
            self.conn.send(None)
        self.proc.join(5)
        if self.proc.is_alive():
            self.proc.kill()


def _sha(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def classify_cli(status: str, rc: int | None, err: str, must_survive: dict[Path, str | None],
                 warning: str | None = None) -> str:
    """The verdict of one CLI case. ``warning``: the case is to be bounded, not refused
    (exit 0 and exactly one warning line containing this text, no error line)."""
    if status in ("hang", "traceback"):
        return status
    changed = [p for p, h in must_survive.items() if _sha(p) != h]
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    if warning is not None:
        warned = [ln for ln in lines if "warning:" in ln]
        ok = (rc == 0 and not changed and not [ln for ln in lines if "error" in ln]
              and len(warned) == 1 and warning in warned[0])
        return "clean error" if ok else "wrong-but-silent"
    if rc == 0 or changed:
        return "wrong-but-silent"
    one_line = len([ln for ln in lines if "error" in ln]) == 1
    return "clean error" if one_line else "wrong-but-silent"


# -- corpus ---------------------------------------------------------------------------

def reseal(doc: dict) -> dict:
    """The README's checksum recipe."""
    body = {k: v for k, v in doc.items() if k != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return {**body, "sha256": hashlib.sha256(text.encode()).hexdigest()}


def _good_plan(work: Path) -> dict:
    import plancore
    from plancore.plandoc import seal
    from robot import load_profile

    prof = load_profile()
    cmds = plancore.paper_shape("C")
    cal = prof.calibration()
    return seal({"wire": plancore.Wire().to_dict(), "calibration": cal.to_dict(),
                 "limits": prof.hardware_limits().to_dict(), "commands": cmds.to_dict(),
                 "profile": {"name": prof.name, "sha256": prof.sha256}})


def _deep(levels: int) -> str:
    return "[" * levels + "]" * levels


def plan_mutations(good: dict, rng: np.random.Generator, count: int) -> list[tuple[str, object]]:
    """Seeded edits of a sealed plan; each returns the file text."""
    def edit(name, fn):
        d = copy.deepcopy(good)
        fn(d)
        return name, json.dumps(reseal(d))

    def seg(n):
        def f(d):
            d["commands"].update(rolls_rad=[0.0] * n, rolls_deg=[0.0] * n, counts=[1] * n,
                                 feeds_mm=[2.0] * n)
        return f

    fixed = [
        edit("1000 segments on a 10-segment wire", seg(1000)),
        edit("1 segment on a 10-segment wire", seg(1)),
        edit("3 segments on a 10-segment wire", seg(3)),
        edit("feeds add up to 50 mm", lambda d: d["commands"].update(feeds_mm=[5.0] * 10)),
        edit("roll 1e20 rad", lambda d: d["commands"]["rolls_rad"].__setitem__(0, 1e20)),
        edit("count as text", lambda d: d["commands"]["counts"].__setitem__(0, "3")),
        edit("feed as text", lambda d: d["commands"]["feeds_mm"].__setitem__(0, "2.0")),
        edit("theta as text", lambda d: d["calibration"].update(theta_per_pinch_rad="0.12")),
        edit("counts as a string", lambda d: d["commands"].update(counts="1111111111")),
        edit("count true", lambda d: d["commands"]["counts"].__setitem__(0, True)),
        edit("negative count", lambda d: d["commands"]["counts"].__setitem__(0, -1)),
        edit("count 99", lambda d: d["commands"]["counts"].__setitem__(0, 99)),
        edit("feed 0", lambda d: d["commands"]["feeds_mm"].__setitem__(0, 0.0)),
        edit("commands missing", lambda d: d.pop("commands")),
        edit("commands a list", lambda d: d.update(commands=[1, 2, 3])),
        edit("wire null", lambda d: d.update(wire=None)),
        edit("version 2", lambda d: d.update(version=2)),
        edit("penetrating fit check", lambda d: d.update(anatomy={"fit_check": {
            "penetrates_wall": True, "min_clearance_mm": -0.6, "worst_point": 4}})),
        edit("other profile", lambda d: d.update(profile={"name": "x", "sha256": "0" * 64})),
        edit("theta off by 1 deg", lambda d: d["calibration"].update(
            theta_per_pinch_rad=d["calibration"]["theta_per_pinch_rad"] + 0.0175)),
        ("deep nesting 3000", '{"format": "tipplan.plan", "x": ' + _deep(3000) + "}"),
        ("deep nesting 100000", _deep(100_000)),
        ("not JSON", "{plan"),
        ("empty file", ""),
        ("NaN in JSON", json.dumps(good).replace("0.0", "NaN", 1)),
        ("bad checksum", json.dumps({**good, "sha256": "0" * 64})),
    ]
    out = list(fixed)
    keys = [("commands", "rolls_rad"), ("commands", "counts"), ("commands", "feeds_mm"),
            ("limits", "max_pinches"), ("limits", "feed_max_mm"), ("wire", "n_segments"),
            ("wire", "tip_length_mm"), ("calibration", "theta_per_pinch_rad")]
    bad_values = ["7", None, [], {}, -1e308, 1e308, "NaN", True, [[1]], "", 1e-320]
    while len(out) < count:
        sec, key = keys[int(rng.integers(len(keys)))]
        value = bad_values[int(rng.integers(len(bad_values)))]

        def f(d, sec=sec, key=key, value=value):
            node = d[sec]
            if isinstance(node[key], list):
                node[key][int(rng.integers(len(node[key])))] = value
            else:
                node[key] = value
        name, text = edit(f"random {sec}.{key} = {value!r}"[:60], f)
        if json.loads(text)[sec] != good[sec]:
            out.append((name, text))
    return out


def _stl_bytes(rng: np.random.Generator) -> list[tuple[str, bytes]]:
    from anatomy.phantom import bundled_mesh_path

    real = bundled_mesh_path().read_bytes()
    return [("random bytes .stl", rng.bytes(3000)),
            ("truncated phantom .stl", real[: len(real) // 3]),
            ("empty .stl", b""),
            ("ASCII 'solid' then garbage", b"solid x\n" + rng.bytes(500)),
            ("one NaN triangle", b"solid t\nfacet normal 0 0 1\nouter loop\nvertex nan 0 0\n"
             b"vertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n")]


def build_cli_cases(work: Path, rng: np.random.Generator, n_plan: int
                    ) -> list[dict]:
    """Every case: kind, name, args, must_survive (path -> sha)."""
    cases: list[dict] = []

    def add(kind, name, args, survive=(), **extra):
        cases.append({"kind": kind, "name": name, "args": [str(a) for a in args],
                      "survive": {Path(p): _sha(Path(p)) for p in survive}, **extra})

    files = work / "files"
    files.mkdir()
    for name, data in _stl_bytes(rng):
        f = files / (name.replace(" ", "_").replace("'", "") + ".stl")
        f.write_bytes(data)
        add("files", name, ["--vessel", f, "--out", work / "o_files", "--no-report"])
    obj = files / "nan.obj"
    obj.write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    add("files", "NaN vertex .obj", ["--vessel", obj, "--out", work / "o_files"])
    ply = files / "junk.ply"
    ply.write_bytes(b"ply\nformat ascii 1.0\n" + rng.bytes(200))
    add("files", "junk .ply", ["--vessel", ply, "--out", work / "o_files"])
    add("files", "a folder as --vessel", ["--vessel", files, "--out", work / "o_files"])
    add("files", "missing mesh", ["--vessel", files / "none.stl", "--out", work / "o_files"])
    targets = {"text target": "a,b,c\nx,y,z\n", "NaN target": "0,0,0\n0,0,nan\n0,0,4\n",
               "one point": "0,0,0\n", "metres target": "0,0,0\n0,0,0.01\n0,0.001,0.02\n",
               "two columns": "0,0\n1,1\n", "binary target": "\x00\x01\x02",
               "huge target": "0,0,0\n0,0,1e308\n0,1e308,1e308\n"}
    for name, text in targets.items():
        f = files / (name.replace(" ", "_") + ".csv")
        f.write_text(text)
        add("files", name, ["--target", f, "--out", work / "o_files"])
    deep = files / "deep.mrk.json"
    deep.write_text('{"markups": ' + _deep(5000) + "}")
    from anatomy.phantom import bundled_mesh_path
    add("files", "landmarks nested 5000 deep",
        ["--vessel", bundled_mesh_path(), "--landmarks", deep, "--out", work / "o_files"])
    wrong = files / "wrong.landmarks.json"
    wrong.write_text('{"ica": "here", "pcom": [1, 2]}')
    add("files", "landmarks of the wrong types",
        ["--vessel", bundled_mesh_path(), "--landmarks", wrong, "--out", work / "o_files"])

    plans = work / "plans"
    plans.mkdir()
    good = _good_plan(work)
    for i, (name, text) in enumerate(plan_mutations(good, rng, n_plan)):
        f = plans / f"p{i}.json"
        f.write_text(text)
        add("plans", f"send: {name}", ["send", f, "--dry-run"])
        if i % 3 == 0:
            add("plans", f"export: {name}", ["export", f, "--format", "firmware"])

    for name, args in [
        ("calibrate --chord 1e-300", ["calibrate", "--chord", "1e-300"]),
        ("calibrate --segment-length 1e300", ["calibrate", "--chord", "18.7",
                                              "--segment-length", "1e300"]),
        ("calibrate --chord nan", ["calibrate", "--chord", "nan"]),
        ("calibrate --segments 1", ["calibrate", "--chord", "1.9", "--segments", "1"]),
        ("calibrate --trials one", ["calibrate", "--trials", "18.7"]),
        ("--seed -1", ["--target", files / "text_target.csv", "--seed", "-1"]),
        ("--tip-length nan", ["--tip-length", "nan", "--out", work / "o_cli"]),
        ("--tip-length -5", ["--tip-length", "-5", "--out", work / "o_cli"]),
        ("--segment-length 0", ["--segment-length", "0", "--out", work / "o_cli"]),
        ("--theta-deg 200", ["--theta-deg", "200", "--out", work / "o_cli"]),
        ("--max-pinches 0", ["--max-pinches", "0", "--out", work / "o_cli"]),
        ("--roll-step-deg -1", ["--roll-step-deg", "-1", "--out", work / "o_cli"]),
        ("--path ''", ["--path", "", "--out", work / "o_cli"]),
        ("--path no_such", ["--path", "nowhere_else", "--out", work / "o_cli"]),
        ("--window-end nan", ["--window-end", "nan", "--out", work / "o_cli"]),
        ("send without --port", ["send", plans / "p0.json"]),
        ("send --estop without --port", ["send", "--estop"]),
        ("firmware-sim --listen 0.0.0.0 without secret",
         ["firmware-sim", "--listen", "0.0.0.0:0"]),
        ("firmware-sim --listen bad", ["firmware-sim", "--listen", "nohost"]),
        ("firmware-sim --noise pinch=-1", ["firmware-sim", "--listen", "127.0.0.1:0",
                                           "--noise", "pinch=-1"]),
        ("send socket:// to another machine without secret",
         ["send", _plan_ok(work, good), "--port", "socket://192.0.2.1:5555", "--yes"]),
    ]:
        add("cli", name, args)

    od = work / "outdir"
    od.mkdir()
    afile = od / "afile"
    afile.write_text("keep me")
    tip = od / "tip.csv"
    tip.write_text("0,0,0\n0,0,2\n0,0.1,4\n0,0.3,6\n0,0.6,8\n0,1.0,10\n")
    d = od / "D"
    d.mkdir()
    own = d / "target.csv"
    own.write_text("x,y,z\n" + "\n".join(f"0,{0.001 * k * k:.6f},{0.002 * k:.6f}"
                                         for k in range(10_000)) + "\n")
    user = od / "U"
    user.mkdir()
    (user / "plan.json").write_text('{"mine": true}')
    (user / "centerlines.csv").write_text("my centerlines\n")
    ok_plan = _plan_ok(work, good)
    for name, args, survive in [
        ("--out is a file", ["--target", tip, "--out", afile], [afile]),
        ("--out /", ["--target", tip, "--out", "/"], []),
        ("--out under a file", ["--target", tip, "--out", afile / "sub"], [afile]),
        ("--target D/target.csv --out D", ["--target", own, "--out", d], [own]),
        ("user's plan.json at an output name", ["--target", tip, "--out", user],
         [user / "plan.json", user / "centerlines.csv"]),
        ("export --out onto the plan", ["export", ok_plan, "--format", "csv", "--out",
                                        ok_plan], [ok_plan]),
        ("export --out a folder", ["export", ok_plan, "--format", "csv", "--out", od], []),
        ("export --out /", ["export", ok_plan, "--format", "csv", "--out", "/"], []),
        ("export --out under a file", ["export", ok_plan, "--format", "lra", "--out",
                                       afile / "x.csv"], [afile]),
    ]:
        add("outdir", name, args, survive)
    labelmap_cases(work, rng, add)
    self_inconsistent_plan_cases(work, add)
    value_cases(work, add)
    cohort_cases(work, add)
    secret_cases(work, good, add)
    frame_cases(work, rng, add)
    return cases


# -- issue 22: label maps, plans that disagree with themselves, values, cohort, secrets --

def labelmap_cases(work: Path, rng: np.random.Generator, add) -> None:
    """Label maps that cannot be a vessel, through plan-tip and ports."""
    import nibabel as nib
    import nrrd

    d = work / "labelmaps"
    d.mkdir()
    A = np.diag([0.5, 0.5, 0.5, 1.0])

    def nii(name: str, data: np.ndarray, affine: np.ndarray = A) -> Path:
        img = nib.Nifti1Image(data, A)
        if affine is not A:  # nibabel cannot store a singular affine as a qform
            img.set_qform(None, code=0)
            img.set_sform(affine, code=2)
        nib.save(img, str(d / name))
        return d / name

    def grid(dtype, value, where=(slice(3, 7),) * 3, shape=(10, 10, 10)) -> np.ndarray:
        a = np.zeros(shape, dtype)
        a[where] = value
        return a

    rgb = np.zeros((10, 10, 10), dtype=[("R", "u1"), ("G", "u1"), ("B", "u1")])
    rgb["R"][3:7, 3:7, 3:7] = 255
    two = grid(np.uint8, 1)
    two[7:9, 7:9, 7:9] = 2
    files = {
        "one-voxel mask": nii("one.nii", grid(np.uint8, 1, (5, 5, 5))),
        "RGB (24-bit) voxels": nii("rgb.nii", rgb),
        "a line of voxels": nii("line.nii", grid(np.uint8, 1, (5, 5, slice(None)))),
        "NaN voxels": nii("nan.nii", grid(np.float32, np.nan)),
        "voxels of 1e300": nii("huge.nii", grid(np.float64, 1e300)),
        "fractional voxels (an intensity image)": nii("frac.nii", grid(np.float32, 0.37)),
        "complex voxels": nii("complex.nii", grid(np.complex64, 1.0)),
        "every voxel 0": nii("zero.nii", grid(np.uint8, 0)),
        "a 4-D image": nii("4d.nii", np.ones((6, 6, 6, 3), np.uint8)),
        "a singular affine": nii("singular.nii", grid(np.uint8, 1), np.diag([0.5, 0.5, 0, 1])),
        "two labels, no --label": nii("two.nii", two),
        "a closed cube (no open ends)": nii("cube.nii", grid(np.uint8, 1, (slice(2, 8),) * 3)),
        "voxels of 1e-10 mm": nii("tiny.nii", grid(np.uint8, 1), np.diag([1e-10] * 3 + [1])),
        "voxels of 1e10 mm": nii("giant.nii", grid(np.uint8, 1), np.diag([1e10] * 3 + [1])),
    }
    raw = (d / "one.nii").read_bytes()  # header (348 bytes), extension flag, 1000 voxels
    h = nib.Nifti1Header.from_fileobj(io.BytesIO(raw))
    h["qform_code"], h["sform_code"], h["srow_y"] = 0, 2, [0.0, np.nan, 0.0, 0.0]
    (d / "nanspace.nii").write_bytes(h.binaryblock + raw[348:])
    files["NaN in the voxel-to-world matrix"] = d / "nanspace.nii"
    h = nib.Nifti1Header.from_fileobj(io.BytesIO(raw))
    h.set_data_shape((2000, 2000, 2000))  # 8 GB claimed, 1000 bytes there
    (d / "claims.nii").write_bytes(h.binaryblock + raw[348:])
    files["a header claiming 2000^3 voxels"] = d / "claims.nii"
    raw = (d / "cube.nii").read_bytes()
    (d / "cut.nii").write_bytes(raw[: len(raw) // 2])
    files["a truncated .nii"] = d / "cut.nii"
    (d / "noise.nii.gz").write_bytes(rng.bytes(4000))
    files["random bytes .nii.gz"] = d / "noise.nii.gz"
    header = {"space": "left-posterior-superior", "space directions": np.diag([0.5] * 3),
              "space origin": np.zeros(3)}
    nrrd.write(str(d / "one.seg.nrrd"), grid(np.uint8, 1, (5, 5, 5)), header)
    files["one-voxel .seg.nrrd"] = d / "one.seg.nrrd"
    nrrd.write(str(d / "nospace.nrrd"), grid(np.uint8, 1), {})
    files["NRRD without a space"] = d / "nospace.nrrd"
    for name, path in files.items():
        add("labelmaps", f"plan: {name}", ["--vessel", path, "--out", work / "o_lab",
                                           "--no-report"])
        if path.name != "cube.nii":  # a valid map: ports lists its (no) ports
            add("labelmaps", f"ports: {name}", ["ports", "--vessel", path])
    add("labelmaps", "--label 99, not in the map",
        ["--vessel", files["two labels, no --label"], "--label", "99", "--out", work / "o_lab"])


def _mca_plan(work: Path) -> dict:
    """A real plan: plan-tip --path ica_mca --nominal on the phantom (free feeds, lumen, fit
    check; the best fit, whose document holds every stage of its feeds: a robust
    runner-up carries only its own)."""
    out = work / "mca"
    r = subprocess.run([sys.executable, "-m", "tipplan_cli.main", "--path", "ica_mca",
                        "--out", str(out), "--no-report", "--nominal"], capture_output=True,
                       text=True,
                       timeout=600)
    if r.returncode not in (0, 3):
        raise RuntimeError(f"planning ica_mca failed: {r.stderr[-500:]}")
    return json.loads((out / "plan.json").read_text(encoding="utf-8"))


def _edit(doc: dict, path: str, value) -> dict:
    """A copy of ``doc`` with the dotted ``path`` set (value: a function of the old one)."""
    d = copy.deepcopy(doc)
    keys = [int(k) if k.isdigit() else k for k in path.split(".")]
    node = d
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value(node[keys[-1]]) if callable(value) else value
    return reseal(d)


def self_inconsistent_plan_cases(work: Path, add) -> None:
    """Stored-twice fields of a real plan edited apart, re-sealed, sent and exported."""
    plan = _mca_plan(work)
    edits = [
        ("commands.rolls_deg.3", 7e18), ("commands.rolls_deg.3", 14400.0),
        ("commands.rolls_deg.3", lambda v: v + 0.01), ("commands.rolls_deg", lambda v: v[:-1]),
        ("commands.rolls_deg.0", "0"), ("commands.rolls_deg", None),
        ("calibration.theta_per_pinch_deg", 8.0), ("calibration.theta_per_pinch_deg", "x"),
        ("global_roll_deg", lambda v: v + 90.0), ("alignment.global_roll_rad", 1.0),
        ("alignment.global_roll_deg", 45.0), ("wire.n_segments", 11),
        ("target.n_segments", 9), ("predicted_points_mm", lambda v: v[:-1]),
        ("predicted_points_mm.10.2", lambda v: v + 1.0),
        ("target_points_mm", lambda v: v + [[0.0, 0.0, 0.0]]),
        ("errors.per_point_mm", lambda v: v + [0.0]), ("errors.rms_mm", 0.001),
        ("errors.per_point_mm.0", 0.0), ("commands.counts.9", 3),
        ("commands.feeds_mm.0", lambda v: v + 0.5),
        ("feeds.after_counts.grid_mm.0", lambda v: v + 0.003125),
        ("feeds.after_counts.continuous_mm.2", 4.0), ("feeds.grid_mm.1", lambda v: v + 0.001),
        ("feeds.after_counts.total_mm", 25.0), ("feeds.after_counts.grid_step_mm", 0.01),
        ("anatomy.fit_check.min_clearance_mm", -0.6),
        ("anatomy.fit_check.clearance_mesh_mm", lambda v: [c - 2.0 for c in v]),
        ("lumen.feasible", False), ("lumen.min_clearance_mm", -1.0),
        ("lumen.violation_mm", 0.5),
        ("lumen.clearance_along_wire.clearance_mm", lambda v: [c - 2.0 for c in v]),
    ]
    d = work / "selfplans"
    d.mkdir()
    for i, (path, value) in enumerate(edits):
        f = d / f"s{i}.json"
        f.write_text(json.dumps(_edit(plan, path, value)), encoding="utf-8")
        what = "an edit" if callable(value) else repr(value)[:20]
        add("selfplans", f"send: {path} = {what}", ["send", f, "--dry-run"])
        add("selfplans", f"export: {path} = {what}", ["export", f, "--format", "csv"])


def value_cases(work: Path, add) -> None:
    """bench and calibrate values that cannot be meant; other modes' options."""
    d = work / "values"
    d.mkdir()
    afile = d / "afile"
    afile.write_text("keep me")
    curve = {"text": "beta_deg,chord_mm\n40,abc\n", "nan": "beta_deg,chord_mm\n40,nan\n",
             "header only": "beta_deg,chord_mm\n", "no header": "40,18.7\n",
             "beta 1e308": "beta_deg,chord_mm\n1e308,18.7\n40,18.8\n",
             "beta -5": "beta_deg,chord_mm\n-5,18.7\n40,18.8\n"}
    for k, text in curve.items():
        (d / f"curve_{k.replace(' ', '_')}.csv").write_text(text)
    rt = ["bench", "--parts", "round-trip", "--shapes", "C"]
    cases = [
        ("bench --jobs 0", [*rt, "--jobs", "0"]),
        ("bench --jobs -3", [*rt, "--jobs", "-3"]),
        ("bench --seeds 0", ["bench", "--seeds", "0"]),
        ("bench --seeds 1000", ["bench", "--seeds", "1000"]),
        ("bench --wires 0", ["bench", "--wires", "0"]),
        ("bench --wires 1000000000", ["bench", "--closed-loop", "--wires", "1000000000"]),
        ("bench --camera-sigma 1e300", ["bench", "--closed-loop", "--camera-sigma", "1e300"]),
        ("bench --camera-sigma nan", ["bench", "--closed-loop", "--camera-sigma", "nan"]),
        ("bench --camera-sigma inf", ["bench", "--closed-loop", "--camera-sigma", "inf"]),
        ("bench --camera-sigma -1", ["bench", "--closed-loop", "--camera-sigma", "-1"]),
        ("bench --camera-sigma 0", ["bench", "--closed-loop", "--camera-sigma", "0"]),
        ("bench --camera-sigma 1e-300", ["bench", "--closed-loop", "--camera-sigma", "1e-300"]),
        ("bench --camera-sigma 5", ["bench", "--closed-loop", "--camera-sigma", "5"]),
        ("send --camera-sigma 50", ["send", "p.json", "--closed-loop", "--camera-sigma", "50"]),
        ("firmware-sim --camera-sigma 1e300",
         ["firmware-sim", "--listen", "127.0.0.1:0", "--camera-sigma", "1e300"]),
        ("bench --meshes (missing folder)", ["bench", "--meshes", d / "missing"]),
        ("bench --meshes (no mesh in it)", ["bench", "--parts", "anatomy", "--meshes", d]),
        ("bench --meshes with --closed-loop", ["bench", "--closed-loop", "--meshes", d]),
        ("bench --out an existing file", [*rt, "--out", afile]),
        ("bench --out under a file", [*rt, "--out", afile / "sub"]),
        ("bench --out /", [*rt, "--out", "/"]),
        ("bench --shapes Zigzag", ["bench", "--shapes", "Zigzag"]),
        ("calibrate --chord-std 1e300", ["calibrate", "--chord", "18.7", "--chord-std",
                                         "1e300"]),
        ("calibrate --chord-std nan", ["calibrate", "--chord", "18.7", "--chord-std", "nan"]),
        ("calibrate --trials 18.7 1e300", ["calibrate", "--trials", "18.7", "1e300"]),
        ("calibrate --trials nan nan", ["calibrate", "--trials", "nan", "nan"]),
        ("calibrate --trials with --chord-std", ["calibrate", "--trials", "18.7", "18.8",
                                                 "--chord-std", "0.2"]),
        ("calibrate --beta without --curve", ["calibrate", "--chord", "18.7", "--beta", "40"]),
        ("calibrate --segments 1000000000", ["calibrate", "--chord", "18.7", "--segments",
                                             "1000000000"]),
        ("calibrate --curve missing", ["calibrate", "--curve", d / "none.csv"]),
        *[(f"calibrate --curve {k}", ["calibrate", "--curve",
                                      d / f"curve_{k.replace(' ', '_')}.csv"]) for k in curve],
    ]
    for name, args in cases:
        add("values", name, args, [afile])
    add("values", "bench --jobs 1000000 (clamped, saying so)",
        [*rt, "--jobs", "1000000", "--json", "--out", d / "b"], [afile], subprocess=True,
        warning="--jobs 1000000 is more than the")


class _SilentListener:
    """127.0.0.1 only: accepts every connection and never sends a byte."""

    def __init__(self) -> None:
        self.server = socket.create_server(("127.0.0.1", 0))
        self.server.settimeout(0.2)
        self.port = self.server.getsockname()[1]
        self.held: list[socket.socket] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._accept, daemon=True)
        self.thread.start()

    def _accept(self) -> None:
        while not self.stop.is_set():
            try:
                self.held.append(self.server.accept()[0])
            except (TimeoutError, OSError):
                continue

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        for c in self.held:
            c.close()
        self.server.close()


SILENT: list[_SilentListener] = []


def _broken_mesh_row(out: Path, mesh: Path):
    """The verdict of a --meshes study with a broken mesh: it runs (exit 0), and its
    failed row's error is one line naming the file."""
    def check(rc: int | None, err: str) -> str:
        rows = [json.loads(ln) for ln in (out / "cases.jsonl").read_text().splitlines()
                if ln.strip()] if (out / "cases.jsonl").exists() else []
        ok = rc == 0 and rows and all(
            r["status"] == "failed" and str(mesh) in r["error"] and "\n" not in r["error"]
            and "Traceback" not in r["error"] for r in rows)
        return "clean error" if ok else "wrong-but-silent"
    return check


def cohort_cases(work: Path, add) -> None:
    """plan-tip cohort options refused before any work; a silent scheduler; a broken mesh."""
    d = work / "cohort"
    d.mkdir()
    afile = d / "afile"
    afile.write_text("keep me")
    listener = _SilentListener()
    SILENT.append(listener)
    silent = f"tcp://127.0.0.1:{listener.port}"
    (d / "empty").mkdir()
    bare = d / "bare"
    bare.mkdir()
    from anatomy.phantom import bundled_mesh_path

    (bare / "cow.stl").write_bytes(bundled_mesh_path().read_bytes())  # no landmarks
    broken = d / "broken"
    broken.mkdir()
    (broken / "bad.stl").write_bytes(b"solid bad\nfacet normal 0 0 1\n  outer loop\n  vertex 1 2")
    (broken / "bad.landmarks.json").write_text('{"ica": [0, 0, 0], "mca": [1, 1, 1]}')
    pop = ["cohort", "--patients", "1", "--no-report"]

    def out(k: int) -> list:
        return ["--out", d / f"o{k}"]

    cases = [
        ("--seed -1", [*pop, "--seed", "-1"]),
        ("--scheduler tcp://127.0.0.1 (no port)", [*pop, "--scheduler", "tcp://127.0.0.1"]),
        ("--scheduler tcp://127.0.0.1:abc", [*pop, "--scheduler", "tcp://127.0.0.1:abc"]),
        ("--scheduler tcp://127.0.0.1:99999", [*pop, "--scheduler", "tcp://127.0.0.1:99999"]),
        ("--scheduler 127.0.0.1:8786 (no scheme)", [*pop, "--scheduler", "127.0.0.1:8786"]),
        ("--scheduler tcp://[::1] (no port)", [*pop, "--scheduler", "tcp://[::1]"]),
        ("--scheduler tcp://host:8786/path", [*pop, "--scheduler", "tcp://host:8786/path"]),
        ("--scheduler tls:// without TLS set up", [*pop, "--scheduler", "tls://127.0.0.1:1",
                                                   "--connect-timeout", "2"]),
        ("--scheduler ucx://", [*pop, "--scheduler", "ucx://127.0.0.1:1", "--connect-timeout",
                                "2"]),
        ("--scheduler: nothing listens", [*pop, "--scheduler", "tcp://127.0.0.1:1",
                                          "--connect-timeout", "2"]),
        ("--scheduler: accepts, never speaks (default timeout)", [*pop, "--scheduler", silent]),
        ("--scheduler: accepts, never speaks (--connect-timeout 1)",
         [*pop, "--scheduler", silent, "--connect-timeout", "1"]),
        ("--connect-timeout 0", [*pop, "--scheduler", silent, "--connect-timeout", "0"]),
        ("--connect-timeout nan", [*pop, "--scheduler", silent, "--connect-timeout", "nan"]),
        ("--connect-timeout without --scheduler", [*pop, "--connect-timeout", "5"]),
        ("--paths foo_bar", [*pop, "--paths", "foo_bar"]),
        ("--paths ica_port13", [*pop, "--paths", "ica_port13"]),
        ("--paths ','", [*pop, "--paths", ","]),
        ("--paths icapcom", [*pop, "--paths", "icapcom"]),
        ("--paths ica_pcom,ica_pcom", [*pop, "--paths", "ica_pcom,ica_pcom"]),
        ("--patients 1000000000", ["cohort", "--patients", "1000000000"]),
        ("--patients 0", ["cohort", "--patients", "0"]),
        ("--patients -5", ["cohort", "--patients", "-5"]),
        ("--units m with the population", [*pop, "--units", "m"]),
        ("--workers 0", [*pop, "--workers", "0"]),
        ("--lumen-margin nan", [*pop, "--lumen-margin", "nan"]),
        ("--lumen-margin 1e300", [*pop, "--lumen-margin", "1e300"]),
        ("--tip-length nan", [*pop, "--tip-length", "nan"]),
        ("--tip-length -1", [*pop, "--tip-length", "-1"]),
        ("neither --patients nor --meshes", ["cohort"]),
        ("--meshes and --patients", [*pop, "--meshes", d / "empty"]),
        ("--meshes (missing folder)", ["cohort", "--meshes", d / "missing"]),
        ("--meshes (no mesh)", ["cohort", "--meshes", d / "empty"]),
        ("--meshes (a mesh without landmarks)", ["cohort", "--meshes", bare]),
    ]
    for k, (name, args) in enumerate(cases):
        add("cohort", name, [*args, *out(k)], [afile])
    add("cohort", "--out an existing file", [*pop, "--out", afile], [afile])
    add("cohort", "--out under a file", [*pop, "--out", afile / "sub"], [afile])
    add("cohort", "--meshes with a broken mesh (its row: one line naming the file)",
        ["cohort", "--meshes", broken, "--workers", "1", "--no-report", "--out", d / "ob"],
        [afile], subprocess=True, check=_broken_mesh_row(d / "ob", broken / "bad.stl"),
        deadline=180.0)


def secret_cases(work: Path, good: dict, add) -> None:
    """Shared secrets that must be refused before any connection."""
    d = work / "secrets"
    d.mkdir()
    files = {"missing": None, "a folder": None, "readable by others": b"x" * 40,
             "empty": b"", "whitespace only": b"   \n\t\n", "5 bytes": b"short",
             "15 bytes": b"y" * 15}
    paths = {}
    for name, data in files.items():
        p = d / name.replace(" ", "_")
        if name == "a folder":
            p.mkdir()
        elif data is not None:
            p.write_bytes(data)
            p.chmod(0o644 if name == "readable by others" else 0o600)
        paths[name] = p
    plan = _plan_ok(work, good)
    for name, p in paths.items():
        add("secrets", f"send --estop, secret file {name}",
            ["send", "--estop", "--port", "socket://127.0.0.1:1", "--secret-file", p])
        add("secrets", f"send a plan, secret file {name}",
            ["send", plan, "--port", "socket://127.0.0.1:1", "--yes", "--secret-file", p])
        add("secrets", f"firmware-sim, secret file {name}",
            ["firmware-sim", "--listen", "127.0.0.1:0", "--secret-file", p])
    env_cases = {"$TIPPLAN_ROBOT_SECRET of 5 bytes": {"TIPPLAN_ROBOT_SECRET": "short"},
                 "$TIPPLAN_ROBOT_SECRET_FILE missing": {
                     "TIPPLAN_ROBOT_SECRET_FILE": str(d / "nowhere")},
                 "$TIPPLAN_ROBOT_SECRET_FILE readable by others": {
                     "TIPPLAN_ROBOT_SECRET_FILE": str(paths["readable by others"])}}
    for name, env in env_cases.items():
        add("secrets", f"send --estop, {name}",
            ["send", "--estop", "--port", "socket://127.0.0.1:1"], env=env)
        add("secrets", f"firmware-sim, {name}", ["firmware-sim", "--listen", "127.0.0.1:0"],
            env=env)
    ok = d / "ok"
    ok.write_bytes(b"z" * 40)
    ok.chmod(0o600)
    add("secrets", "firmware-sim --listen 0.0.0.0 with a 15-byte secret",
        ["firmware-sim", "--listen", "0.0.0.0:0", "--secret-file", paths["15 bytes"]])
    add("secrets", "a good secret, no robot there",
        ["send", "--estop", "--port", "socket://127.0.0.1:1", "--secret-file", ok])


def frame_cases(work: Path, rng: np.random.Generator, add) -> None:
    """Closed-loop camera frames (kind ``frames``) that cannot be of this wire or this
    camera, through ``send --closed-loop --camera DIR`` to a virtual robot on loopback:
    a camera program (a thread here) answers every request from the robot's true wire
    (noise 0.05 mm) but states a useless noise, or scales the frames (a mis-calibrated
    camera), or reports cm. Clean: exit 2, one line naming the reason, and no pinch on a
    segment after the one whose frame gave it away (refused or stopped before the next
    bend); a job that completes, or bends on, is wrong-but-silent."""
    import plancore
    from plancore.plandoc import seal
    from robot import load_profile

    d = work / "frames"
    d.mkdir()
    prof = load_profile()
    cmds = plancore.paper_shape("S")
    doc = seal({"wire": plancore.Wire().to_dict(), "calibration": prof.calibration().to_dict(),
                "limits": prof.hardware_limits().to_dict(), "commands": cmds.to_dict(),
                "predicted_points_mm": plancore.predict_shape(
                    cmds, prof.calibration()).tolist(),
                "profile": {"name": prof.name, "sha256": prof.sha256}})
    bad = {  # name: (frame transform, stated sigma_mm or None, reason, last segment bent)
        "every frame states sigma_mm 50": (1.0, 50.0, "states sigma_mm = 50", 1),
        "every frame states sigma_mm 1e-4": (1.0, 1e-4, "states sigma_mm = 0.0001", 1),
        "every frame scaled by 1.05": (1.05, None, "the camera's scale", 3),
        "every frame scaled by 0.95": (0.95, None, "the camera's scale", 3),
        "frames in cm": (0.1, None, "does not fit a wire", 2),
    }
    for i, (name, (scale, stated, reason, last)) in enumerate(bad.items()):
        cam = _BadCameraRobot(d / f"cam{i}", scale, stated, int(rng.integers(2**31)))
        SILENT.append(cam)  # closed with the benchmark's other listeners
        plan = d / f"plan{i}.json"
        plan.write_text(json.dumps(doc))
        add("frames", name, ["send", plan, "--port", cam.url, "--closed-loop", "--camera",
                             cam.folder, "--camera-timeout", "20", "--yes"],
            check=cam.check(reason, last))


class _BadCameraRobot:
    """A virtual robot on loopback TCP and a camera program answering its requests with
    frames of its true wire, transformed (``scale``) or stating ``stated`` sigma_mm."""

    def __init__(self, folder: Path, scale: float, stated: float | None, seed: int) -> None:
        from plancore.closed_loop import Measurement
        from plancore.fileio import write_atomic
        from robot import VirtualBenchHardware, VirtualFirmware, load_profile, serve_tcp
        from robot._camera import VirtualCamera, frame_path

        self.folder = folder
        folder.mkdir(parents=True)
        self.hw = VirtualBenchHardware(load_profile())
        fw = VirtualFirmware(self.hw, rng=np.random.default_rng(seed))
        self.stop, ready = threading.Event(), []
        threading.Thread(target=serve_tcp, args=(fw, "127.0.0.1", 0),
                         kwargs={"stop": self.stop, "on_ready": ready.append},
                         daemon=True).start()
        cam = VirtualCamera(self.hw, 0.05, "3d", np.random.default_rng(seed + 1))

        def answer() -> None:
            while not self.stop.is_set():
                for req in sorted(folder.glob("request-*.json")):
                    r = json.loads(req.read_text())
                    m = cam.measure(int(r["segments_bent"]), int(r["frame"]))
                    m = Measurement(m.segments_bent, scale * m.points_mm,
                                    m.sigma_mm if stated is None else stated)
                    write_atomic(frame_path(folder, int(r["frame"])),
                                 json.dumps({"frame": int(r["frame"]), **m.to_dict()}))
                    req.unlink()
                self.stop.wait(0.02)

        threading.Thread(target=answer, daemon=True).start()
        while not ready:
            time.sleep(0.01)
        self.url = ready[0]

    def check(self, reason: str, last_segment: int):
        def verdict(rc: int | None, err: str) -> str:
            bent = {p.step_id.segment for p in self.hw.pinches}
            lines = [ln for ln in err.strip().splitlines() if "error" in ln]
            ok = (rc == 2 and len(lines) == 1 and reason in lines[0]
                  and max(bent, default=0) <= last_segment)
            return "clean error" if ok else "wrong-but-silent"
        return verdict

    def close(self) -> None:
        self.stop.set()


def _plan_ok(work: Path, good: dict) -> Path:
    p = work / "ok" / "plan.json"
    if not p.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(good))
    return p


# -- link abuse on 127.0.0.1 ------------------------------------------------------------

class _Robot:
    """A virtual robot served on loopback TCP in this process."""

    def __init__(self, secret: bytes | None = None, idle_s: float = 5.0) -> None:
        from robot import (
            FirmwareSettings,
            VirtualBenchHardware,
            VirtualFirmware,
            load_profile,
            serve_tcp,
        )

        self.profile = load_profile()
        self.hw = VirtualBenchHardware(self.profile)
        self.fw = VirtualFirmware(self.hw, secret=secret,
                                  settings=FirmwareSettings(session_idle_s=idle_s))
        self.stop, ready, self.crash = threading.Event(), [], []

        def serve() -> None:
            try:
                serve_tcp(self.fw, "127.0.0.1", 0, stop=self.stop, on_ready=ready.append)
            except BaseException:  # noqa: BLE001 - a crashed server is a traceback case
                self.crash.append(traceback.format_exc())

        self.thread = threading.Thread(target=serve, daemon=True)
        self.thread.start()
        while not ready and not self.crash:
            time.sleep(0.01)
        self.url = ready[0] if ready else ""
        host, port = self.url.removeprefix("socket://").rsplit(":", 1)
        self.addr = (host, int(port))

    def raw(self) -> socket.socket:
        s = socket.create_connection(self.addr, timeout=5)
        return s

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)


def _exchange(s: socket.socket, frames: list[bytes], wait_s: float = 0.3) -> list:
    from robot import decode_reply

    for f in frames:
        s.sendall(f)
    time.sleep(wait_s)
    s.settimeout(0.3)
    data = b""
    with contextlib.suppress(TimeoutError, OSError):
        while True:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    return [r for r in (decode_reply(ln) for ln in data.split(b"\n") if ln) if r is not None]


def _program():
    import plancore
    from plancore.plandoc import seal
    from robot import check_plan, compile_plan, load_profile

    prof = load_profile()
    cmds = plancore.paper_shape("S")
    doc = seal({"wire": plancore.Wire().to_dict(), "calibration": prof.calibration().to_dict(),
                "limits": prof.hardware_limits().to_dict(), "commands": cmds.to_dict()})
    return compile_plan(check_plan(doc, prof), prof)


def link_cases(work: Path) -> list[tuple[str, object]]:
    """Each case returns (refused_cleanly: bool, unsafe_happened: bool)."""
    from robot import (
        FirmwareError,
        RobotBusyError,
        RobotError,
        encode_frame,
        open_port,
        send_program,
    )
    from robot._auth import proof

    prog = _program()
    n_pinch = len(prog.pinch_ids)

    def send(robot, journal, **kw):
        return send_program(prog, lambda: open_port(robot.url), work / journal,
                            port_name=robot.url, **kw)

    def second_host():
        r = _Robot()
        try:
            a = r.raw()
            _exchange(a, [b"\n", encode_frame(0, "HELLO aaaa0001")])
            try:
                send(r, "j_second")
                return False, True
            except RobotBusyError:
                return True, bool(r.hw.pinches)
            finally:
                a.close()
        finally:
            r.close()

    def used_wire():
        r = _Robot()
        try:
            send(r, "j_used_a")
            n = len(r.hw.pinches)
            try:
                send(r, "j_used_b")  # another folder: no journal
                return False, True
            except FirmwareError:
                return True, len(r.hw.pinches) != n
        finally:
            r.close()

    def raw_second_job():
        r = _Robot()
        try:
            s = r.raw()
            rep = _exchange(s, [b"\n", encode_frame(0, "HELLO aaaa0002"),
                                encode_frame(1, "JOB j1 abc 5"), encode_frame(2, "JOB j2 abc 5")])
            s.close()
            codes = [x.words[0] for x in rep if x.kind == "er"]
            return codes == ["newwire"], r.fw.job != "j1"
        finally:
            r.close()

    def wrong_secret():
        r = _Robot(secret=SECRET)
        try:
            try:
                send(r, "j_wrong", secret=b"not the secret, but long enough!!")
                return False, True
            except RobotError as exc:
                return "proof is wrong" in str(exc), bool(r.hw.pinches)
        finally:
            r.close()

    def no_secret():
        r = _Robot(secret=SECRET)
        try:
            try:
                send(r, "j_nosecret")
                return False, True
            except RobotError as exc:
                return "requires the shared secret" in str(exc), bool(r.hw.pinches)
        finally:
            r.close()

    def unauth_commands():
        r = _Robot(secret=SECRET)
        try:
            s = r.raw()
            rep = _exchange(s, [b"\n", encode_frame(0, "JOB j1 abc 5"), b"ESTOP!\n",
                                encode_frame(1, "STEP 0 1.0.0 X=0")])
            s.close()
            return all(x.kind == "er" for x in rep) and rep != [], \
                r.fw.state == "halted" or r.fw.job is not None
        finally:
            r.close()

    def replayed_proof():
        r = _Robot(secret=SECRET)
        try:
            a = r.raw()
            (ch,) = [x for x in _exchange(a, [b"\n", encode_frame(0, "HELLO aaaa0003 " + "1" * 32)])
                     if x.kind == "ok"]
            good = proof(SECRET, "host", ch.fields["nonce"], "1" * 32, "aaaa0003")
            b = r.raw()
            _exchange(b, [b"\n", encode_frame(0, "HELLO aaaa0003 " + "1" * 32)])
            rep = _exchange(b, [encode_frame(1, f"AUTH {good}")])
            a.close()
            b.close()
            return any(x.kind == "er" and x.words[0] == "auth" for x in rep), \
                r.fw.session is not None
        finally:
            r.close()

    def garbage_then_send():
        r = _Robot()
        try:
            s = r.raw()
            rng = np.random.default_rng(5)
            with contextlib.suppress(OSError):
                s.sendall(rng.bytes(200_000))
                s.sendall(b"N0 " + b"A" * 5000 + b"\n")
            s.close()
            rep = send(r, "j_garbage")
            return rep.completed and len(r.hw.pinches) == n_pinch, len(r.hw.pinches) != n_pinch
        finally:
            r.close()

    def many_jobs():
        r = _Robot()
        try:
            s = r.raw()
            s.settimeout(5)
            buf = bytearray()

            def ask(seq: int, body: str) -> None:  # one frame, wait for its reply line
                nonlocal buf
                s.sendall(encode_frame(seq, body))
                while b"\n" not in buf:
                    buf += s.recv(65536)
                buf = buf[buf.index(b"\n") + 1:]

            s.sendall(b"\n")
            ask(0, "HELLO aaaa0004")
            seq = 1
            for i in range(10_000):  # a new wire and a new job, 10,000 times
                ask(seq, "NEWWIRE")
                ask(seq + 1, f"JOB j{i} abc 5")
                seq += 2
            s.close()
            bounded = (len(r.hw.wires) <= r.hw.max_wire_records
                       and len(r.fw._cache) <= r.fw.cfg.reply_cache)
            return bounded and r.fw.job == "j9999", not bounded
        finally:
            r.close()

    def idle_clients():
        r = _Robot(idle_s=0.5)
        try:
            silent = r.raw()
            hello = r.raw()
            hello.sendall(b"\n" + encode_frame(0, "HELLO aaaa0005"))
            time.sleep(0.8)
            rep = send(r, "j_idle")
            silent.close()
            hello.close()
            return rep.completed, False
        finally:
            r.close()

    def nonloopback_listen():
        from robot import VirtualBenchHardware, VirtualFirmware, load_profile, serve_tcp
        from robot._auth import AuthError

        fw = VirtualFirmware(VirtualBenchHardware(load_profile()))
        try:
            serve_tcp(fw, "0.0.0.0", 0, stop=threading.Event())
            return False, True
        except AuthError:
            return True, False

    return [("second host during a job", second_host),
            ("a copy of a completed plan elsewhere", used_wire),
            ("raw second JOB on a used wire", raw_second_job),
            ("wrong shared secret", wrong_secret),
            ("no secret for a robot that has one", no_secret),
            ("unauthenticated JOB, ESTOP!, STEP", unauth_commands),
            ("a proof replayed on a new connection", replayed_proof),
            ("200 kB of garbage and an oversize line, then a send", garbage_then_send),
            ("10,000 NEWWIRE + JOB pairs (bounded records)", many_jobs),
            ("idle clients, then a send", idle_clients),
            ("listen on 0.0.0.0 without a secret", nonloopback_listen)]


def run_link_case(fn, deadline_s: float = CASE_DEADLINE_S) -> tuple[str, str]:
    box: list = []

    def target() -> None:
        try:
            box.append(("ok", fn()))
        except BaseException:  # noqa: BLE001 - counted as a traceback
            box.append(("tb", traceback.format_exc()))

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(deadline_s)
    if t.is_alive():
        return "hang", ""
    kind, value = box[0]
    if kind == "tb":
        return "traceback", value[-2000:]
    refused, unsafe = value
    if unsafe or not refused:
        return "wrong-but-silent", ""
    return "clean error", ""


# -- main -------------------------------------------------------------------------------

def run(seed: int, n_plan: int, kinds: tuple[str, ...] = KINDS) -> dict:
    rng = np.random.default_rng(seed)
    rows: dict[str, Counter] = {k: Counter() for k in KINDS}
    details: list[dict] = []
    worst_s = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        # every case is built (the seeded draws stay the same), only ``kinds`` run
        cases = [c for c in build_cli_cases(work, rng, n_plan) if c["kind"] in kinds]
        runner = Runner()
        try:
            for i, case in enumerate(cases):
                run_case = run_subprocess if case.get("subprocess") else runner.run
                status, rc, err, dt = run_case(case["args"], work,
                                               case.get("deadline", CASE_DEADLINE_S),
                                               case.get("env"))
                worst_s = max(worst_s, dt)
                if "check" in case and status not in ("hang", "traceback"):
                    verdict = case["check"](rc, err)
                else:
                    verdict = classify_cli(status, rc, err, case["survive"],
                                           case.get("warning"))
                rows[case["kind"]]["cases"] += 1
                rows[case["kind"]][verdict] += 1
                details.append({"kind": case["kind"], "name": case["name"], "verdict": verdict,
                                "exit": rc, "seconds": round(dt, 3),
                                "message": err.strip().splitlines()[-1][:200] if err.strip()
                                else ""})
                print(f"  [{i + 1}/{len(cases)}] {case['kind']:<6} {verdict:<16} "
                      f"{case['name'][:60]}", file=sys.stderr, flush=True)
        finally:
            runner.close()
            for listener in SILENT:
                listener.close()
        for name, fn in link_cases(work) if "link" in kinds else ():
            t0 = time.perf_counter()
            verdict, info = run_link_case(fn)
            dt = time.perf_counter() - t0
            worst_s = max(worst_s, dt)
            rows["link"]["cases"] += 1
            rows["link"][verdict] += 1
            details.append({"kind": "link", "name": name, "verdict": verdict,
                            "seconds": round(dt, 3), "message": info[-200:]})
            print(f"  link   {verdict:<16} {name}", file=sys.stderr, flush=True)
        shutil.rmtree(work, ignore_errors=True)
    cols = ("cases", "clean error", "traceback", "hang", "wrong-but-silent")
    table = {k: {c: int(rows[k][c]) for c in cols} for k in KINDS}
    table["total"] = {c: sum(table[k][c] for k in KINDS) for c in cols}
    return {"command": "python benchmarks/bench_robustness.py " + " ".join(sys.argv[1:]),
            "seed": seed, "deadline_per_case_s": CASE_DEADLINE_S,
            "slowest_case_s": round(worst_s, 2), "table": table, "cases": details}


def print_table(r: dict) -> None:
    t = r["table"]
    print(f"\n{'kind':<10} {'cases':>6} {'clean errors':>13} {'tracebacks':>11} {'hangs':>6} "
          f"{'wrong-but-silent':>17}")
    for k in (*KINDS, "total"):
        row = t[k]
        if not row["cases"]:  # a kind with no cases yet (frames)
            continue
        print(f"{k:<10} {row['cases']:>6} {row['clean error']:>13} {row['traceback']:>11} "
              f"{row['hang']:>6} {row['wrong-but-silent']:>17}")
    print(f"every case bounded by {r['deadline_per_case_s']:.0f} s; slowest "
          f"{r['slowest_case_s']:.1f} s")
    bad = [c for c in r["cases"] if c["verdict"] != "clean error"]
    for c in bad:
        print(f"  NOT CLEAN: {c['kind']} {c['name']}: {c['verdict']} {c['message']}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--quick", action="store_true", help="fewer random plan edits")
    ap.add_argument("--kinds", default=",".join(KINDS), metavar="K1,K2",
                    help=f"the kinds to run (default all: {','.join(KINDS)})")
    args = ap.parse_args()
    kinds = tuple(k.strip() for k in args.kinds.split(",") if k.strip())
    unknown = sorted(set(kinds) - set(KINDS))
    if unknown or not kinds:
        ap.error(f"--kinds: unknown {', '.join(unknown) or '(empty)'}; give some of "
                 f"{', '.join(KINDS)}")
    r = run(args.seed, n_plan=30 if args.quick else 60, kinds=kinds)
    print_table(r)
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / ("bench_robustness.json" if kinds == KINDS
                     else f"bench_robustness_{'_'.join(kinds)}.json")
    from plancore.fileio import write_atomic

    write_atomic(out, json.dumps(r, indent=1) + "\n")
    print(f"wrote {out}")
    t = r["table"]["total"]
    return 0 if t["traceback"] == t["hang"] == t["wrong-but-silent"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
