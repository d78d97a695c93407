"""``plan-tip firmware-sim``: the virtual robot, serving the firmware protocol on TCP or a pty."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np

from plancore.execution import ExecutionNoise
from plancore.fileio import write_atomic
from robot import (
    FaultInjector,
    FaultSpec,
    FirmwareSettings,
    RobotError,
    VirtualBenchHardware,
    VirtualFirmware,
    load_profile,
    open_pty,
    serve_pty,
    serve_tcp,
)
from robot._auth import SECRET_ENV, SECRET_FILE_ENV, load_secret
from tipplan_cli.commands._common import camera_sigma_mm, seed_int

NAME = "firmware-sim"
HELP = "run the virtual robot (firmware protocol + simulated wire) on TCP or a pty"
EXAMPLES = """\
  plan-tip firmware-sim --listen 127.0.0.1:5555
  plan-tip firmware-sim --pty --seed 3 --noise pinch=0.2,roll=0.1,feed=0.01 --record run.json
  plan-tip firmware-sim --listen 127.0.0.1:5555 --faults drop=1e-3,corrupt=1e-3,cut=20"""

_NOISE_KEYS = {"wire": "wire_theta_sigma_rad", "pinch": "pinch_theta_sigma_rad",
               "roll": "roll_sigma_rad", "feed": "feed_sigma_mm"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--listen", metavar="HOST:PORT",
                       help="serve on TCP (connect with --port socket://HOST:PORT); port 0 "
                            "picks a free one")
    where.add_argument("--pty", action="store_true",
                       help="serve on a new pseudo-terminal (its path is printed)")
    p.add_argument("--seed", type=seed_int, default=0,
                   help="seed of noise, faults and boot ids (default 0)")
    p.add_argument("--noise", default="", metavar="K=V,...",
                   help="execution noise sigmas: wire=DEG (per wire), pinch=DEG (per pinch), "
                        "roll=DEG, feed=MM; default none")
    p.add_argument("--faults", default="", metavar="K=V,...",
                   help="fault injection: drop=RATE, dup=RATE, corrupt=RATE (per byte), "
                        "cut=STEP[+STEP] (cut the connection after those steps), "
                        "reboot=STEP")
    p.add_argument("--profile", type=Path, metavar="FILE",
                   help="the bench's profile TOML (default: the shipped paper-bench profile)")
    p.add_argument("--wire-theta-deg", type=float, metavar="DEG",
                   help="the virtual wire's true bend per pinch (default: the profile's "
                        "calibration)")
    p.add_argument("--time-scale", type=float, default=0.0, metavar="F",
                   help="simulate motion time x F (0 = steps complete at once; 1 = real time)")
    p.add_argument("--record", type=Path, metavar="FILE",
                   help="write every applied pinch and the wire shapes as JSON on exit")
    p.add_argument("--once", action="store_true",
                   help="exit after one job has completed (and, on TCP, the host left)")
    p.add_argument("--camera-sigma", type=camera_sigma_mm, default=0.05, metavar="MM",
                   help="its camera (for send --closed-loop --camera sim): noise per point and "
                        "axis, mm (default 0.05)")
    p.add_argument("--secret-file", type=Path, metavar="FILE",
                   help=f"file holding the shared secret hosts must prove (default "
                        f"${SECRET_FILE_ENV}, else ${SECRET_ENV}); required to listen on an "
                        "address other than loopback")


def parse_noise(text: str) -> ExecutionNoise:
    """``wire=DEG,pinch=DEG,roll=DEG,feed=MM`` -> ExecutionNoise (rad, mm)."""
    kw: dict[str, float] = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        key, eq, value = item.partition("=")
        if key not in _NOISE_KEYS or not eq:
            raise RobotError(f"--noise item {item!r}: expected wire=DEG, pinch=DEG, roll=DEG "
                             "or feed=MM")
        try:
            x = float(value)
        except ValueError:
            raise RobotError(f"--noise {key}={value!r}: not a number") from None
        if not math.isfinite(x) or x < 0:
            raise RobotError(f"--noise {key}={value!r}: must be a finite number >= 0")
        kw[_NOISE_KEYS[key]] = x if key == "feed" else math.radians(x)
    return ExecutionNoise(**kw)


def _parse_listen(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise RobotError(f"--listen {text!r}: expected HOST:PORT, e.g. 127.0.0.1:5555")
    return host, int(port)


def record_of(hw: VirtualBenchHardware, fw: VirtualFirmware, counts: dict[str, int],
              args: argparse.Namespace) -> dict[str, Any]:
    """JSON-ready record of everything the virtual robot did."""
    return {
        "format": "tipplan.firmware-sim-record", "version": 1,
        "seed": args.seed, "noise": args.noise, "faults": args.faults,
        "boot_ids": fw.boot_ids, "fault_counts": dict(counts),
        "mechanical_faults": hw.faults,
        "pinches": [{"job": p.job, "ordinal": p.ordinal, "step_id": str(p.step_id),
                     "theta_rad": p.theta_rad, "beta_deg": p.beta_deg} for p in hw.pinches],
        "wires": {job: {"points_mm": run.shape().tolist(), "rolls_rad": run.rolls_rad,
                        "feeds_mm": run.feeds_mm, "bends_rad": run.bends_rad}
                  for job, run in hw.wires.items()},
    }


class _HaltNotice:
    """The serve loop's ``until``: says once on stderr when the virtual robot halts (it
    then refuses every job until restarted, like a real board); with ``once``, stops
    the loop after a completed job."""

    def __init__(self, fw: VirtualFirmware, once: bool) -> None:
        self.fw, self.once, self.told = fw, once, False

    def __call__(self) -> bool:
        state = self.fw.state
        if state == "halted" and not self.told:
            self.told = True
            print(f"virtual robot halted ({self.fw.halted}): it refuses every job until "
                  "restarted; stop it (Ctrl-C) and run plan-tip firmware-sim again",
                  file=sys.stderr, flush=True)
        return self.once and state == "done"


def _terminate(signum: int, frame: Any) -> None:
    """SIGTERM (kill, systemd, a test harness) stops the robot like Ctrl-C does, so the
    --record file is still written."""
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    profile = load_profile(args.profile)
    secret = load_secret(args.secret_file)
    noise = parse_noise(args.noise)
    faults = FaultSpec.parse(args.faults)
    if not math.isfinite(args.time_scale) or args.time_scale < 0:
        raise RobotError("--time-scale must be a finite number >= 0")
    theta = None if args.wire_theta_deg is None else math.radians(args.wire_theta_deg)
    if theta is not None and not 0 < theta < math.pi:
        raise RobotError("--wire-theta-deg must be in (0, 180)")
    seeds = np.random.SeedSequence(args.seed).spawn(3)
    hw = VirtualBenchHardware(profile, noise, np.random.default_rng(seeds[0]), theta)
    fw = VirtualFirmware(hw, rng=np.random.default_rng(seeds[1]),
                         settings=FirmwareSettings(time_scale=args.time_scale), secret=secret)
    until = _HaltNotice(fw, once=args.once)
    injector = FaultInjector(faults, np.random.default_rng(seeds[2]), fw)
    auth = "hosts must prove the shared secret" if secret is not None else "no secret"
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main else None
    try:
        if args.pty:
            master, _slave, path = open_pty()  # the slave stays open: the pty survives
            print(f"virtual robot on pty {path} (boot id {fw.boot_id}, {auth}); "
                  f"connect with --port {path}", flush=True)
            serve_pty(fw, master, injector=injector, until=until)
        else:
            host, port = _parse_listen(args.listen)

            from robot._camera import default_sim_folder, serve_folder_camera

            cam_stop = threading.Event()

            def ready(url: str) -> None:
                # the camera's folder is named after the port really bound (--listen HOST:0)
                cam_dir = default_sim_folder(url.removeprefix("socket://"))
                threading.Thread(target=serve_folder_camera, args=(cam_dir, hw),
                                 kwargs={"sigma_mm": args.camera_sigma, "stop": cam_stop,
                                         "rng": np.random.default_rng(seeds[2].spawn(1)[0])},
                                 daemon=True).start()
                print(f"virtual robot listening on {url} (boot id {fw.boot_id}, {auth}); "
                      f"its camera answers in {cam_dir}", flush=True)

            try:
                serve_tcp(fw, host, port, injector=injector, on_ready=ready, until=until)
            except OSError as exc:
                raise RobotError(f"--listen {args.listen}: cannot listen ({exc.strerror})"
                                 ) from None
    except KeyboardInterrupt:
        print("virtual robot stopped", file=sys.stderr)
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)
    if args.record is not None:
        record = record_of(hw, fw, dict(injector.counts), args)
        write_atomic(args.record, json.dumps(record, indent=1) + "\n")
        print(f"wrote {args.record}: {len(hw.pinches)} pinches", file=sys.stderr)
    return 0
