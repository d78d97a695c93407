"""``plan-tip send``: run a sealed plan on the robot over a serial link (or the virtual one)."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from robot import (
    Journal,
    Link,
    Program,
    RobotError,
    Step,
    check_plan,
    compile_plan,
    load_profile,
    open_port,
    read_plan,
    send_program,
)
from robot._auth import SECRET_ENV, SECRET_FILE_ENV, load_secret
from robot._link import DEFAULT_BAUD, RESTART_HINT, PortOpenError

from ._common import camera_sigma_mm

NAME = "send"
HELP = "stream a plan to the shaping robot (resumes after a crash; --dry-run to check only)"
EXAMPLES = """\
  plan-tip send plan.json --dry-run
  plan-tip send plan.json --port /dev/ttyACM0
  plan-tip send plan.json --port socket://127.0.0.1:5555 --yes
  plan-tip send --estop --port /dev/ttyACM0
  plan-tip send plan.json --port socket://127.0.0.1:5555 --closed-loop --camera sim --yes
  plan-tip send plan.json --port /dev/ttyACM0 --closed-loop --camera ./camera-folder"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan", nargs="?", type=Path, help="sealed plan JSON (from plan-tip plan)")
    p.add_argument("--port", metavar="URL",
                   help="pyserial URL: /dev/ttyACM0, COM3, socket://HOST:PORT, loop://")
    p.add_argument("--baud", type=int, default=DEFAULT_BAUD, help="baud rate (default 115200)")
    p.add_argument("--profile", type=Path, metavar="FILE",
                   help="robot profile TOML (default: the shipped paper-bench profile)")
    p.add_argument("--force", action="store_true",
                   help="run a plan made for another profile or calibration")
    p.add_argument("--dry-run", action="store_true",
                   help="check and compile only; print the program summary, send nothing")
    p.add_argument("--yes", action="store_true",
                   help="do not ask before the first bend (for scripts)")
    p.add_argument("--restart", action="store_true",
                   help="a new wire is loaded: start a new job even if the journal holds an "
                        "unfinished or a completed job of this plan")
    p.add_argument("--estop", action="store_true",
                   help="only send the emergency stop line to --port and exit")
    p.add_argument("--closed-loop", action="store_true",
                   help="measure the bent part after every segment, learn this wire's bend "
                        "per pinch and re-plan the rest (docs/closed_loop.md)")
    p.add_argument("--camera", metavar="sim|DIR",
                   help="closed loop: 'sim' = the virtual robot's camera (plan-tip "
                        "firmware-sim serves it), or the folder a lab camera answers in")
    p.add_argument("--camera-sigma", type=camera_sigma_mm, default=0.05, metavar="MM",
                   help="closed loop: camera noise per point and axis the estimate assumes "
                        "(default 0.05 mm; a frame file may state its own)")
    p.add_argument("--camera-mode", choices=("3d", "plane"), default="3d",
                   help="closed loop: 3d (x y z per joint) or plane (y z, one camera)")
    p.add_argument("--camera-timeout", type=float, default=60.0, metavar="S",
                   help="closed loop: seconds to wait for each camera frame (default 60)")
    p.add_argument("--secret-file", type=Path, metavar="FILE",
                   help=f"file holding the robot's shared secret (default ${SECRET_FILE_ENV}, "
                        f"else ${SECRET_ENV}); needed for socket:// to another machine and "
                        "for a robot that asks for it")


def _summary(program: Program) -> str:
    cmds = program.plan.commands
    lines = [f"plan {program.plan.sha256[:12]}...  profile {program.profile.name}  "
             f"beta {program.plan.pinch_level.beta_deg:g} deg  "
             f"theta* {program.plan.calibration.theta_per_pinch_deg:.4f} deg/pinch",
             "   k  roll plan [deg]  roll robot [deg]  roll error [deg]  pinches  feed [mm]"]
    for i in range(program.n_segments):
        robot_deg = math.degrees(program.roll_executed_rad[i])
        lines.append(f"  {i + 1:2d}  {cmds.rolls_deg[i]:15.4f}  {robot_deg:16.4f}  "
                     f"{math.degrees(program.roll_error_rad[i]):16.2e}  {cmds.counts[i]:7d}  "
                     f"{program.feed_steps[i] / program.profile.stage_steps_per_mm:9.4f}")
    lines.append(f"{len(program.steps)} steps, {len(program.pinch_ids)} pinches, about "
                 f"{program.duration_s:.0f} s")
    return "\n".join(lines)


def shaft_line(program: Program) -> str:
    """What the operator does after the wire is shaped: the turn of the shaft, in words."""
    from plancore.orientation import shaft_turn_text

    roll = program.plan.document.get("global_roll_deg")
    if roll is None:
        return "next: load the wire (the plan states no global roll: no turn of the shaft)"
    return f"next: load the wire, then {shaft_turn_text(float(roll))}"


def _ask(step: Step, resumed: bool) -> bool:
    what = "resuming the job; next" if resumed else "about to"
    print(f"{what} bend: step {step.ordinal} ({step.id}: {step.meaning}).\n"
          "Is the wire loaded with its tip at the bend point and the area clear? [y/N] ",
          end="", file=sys.stderr, flush=True)
    answer = sys.stdin.readline().strip().lower()
    if not sys.stderr.isatty():  # the typed newline is not in a logged stderr: end the line
        print(file=sys.stderr)
    return answer in ("y", "yes")


def _estop(url: str, baud: int, secret: bytes | None) -> int:
    try:
        port = open_port(url, baud)
    except PortOpenError as exc:
        raise PortOpenError(exc.url, exc.reason, f"{exc.hint} the emergency stop was NOT "
                            "sent: use the robot's stop button or power switch") from None
    link = Link(port, secret=secret)
    link.send_estop()  # at once: an open robot acts on it before any handshake
    note = ""
    if secret is not None:
        # a robot with a secret ignores it from an unauthenticated connection: log in
        # (another host may own the session; authentication is enough) and stop again
        from robot._errors import RobotBusyError

        try:
            link.hello(f"{int.from_bytes(os.urandom(4), 'big'):08x}")
        except RobotBusyError:
            pass
        except RobotError as exc:
            note = f" (authentication failed: {exc}; if the robot still moves, use its stop " \
                   "button or power switch)"
        link.send_estop()
    link.close()
    print(f"emergency stop sent to {url}{note}; the robot refuses every job until you "
          f"{RESTART_HINT}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.estop:
        if not args.port:
            raise RobotError("--estop needs --port URL")
        return _estop(args.port, args.baud, load_secret(getattr(args, "secret_file", None)))
    if args.plan is None:
        raise RobotError("give the plan file: plan-tip send plan.json --port URL")
    profile = load_profile(args.profile)
    checked = check_plan(read_plan(args.plan), profile, force=args.force)
    for w in checked.warnings:
        print(f"plan-tip send: warning (--force): {w}", file=sys.stderr)
    program = compile_plan(checked, profile)
    closed = getattr(args, "closed_loop", False)  # plan --send builds its own namespace
    if not closed and getattr(args, "camera", None):
        raise RobotError("--camera is for closed-loop shaping: add --closed-loop")
    if args.dry_run:
        print(_summary(program))
        if closed:
            print(_closed_loop_summary(program))
        print(shaft_line(program))
        _navigation_advice(checked.document)
        return 0
    if not args.port:
        raise RobotError("give --port URL (e.g. /dev/ttyACM0 or socket://127.0.0.1:5555), or "
                         "--dry-run")
    if not args.yes and not sys.stdin.isatty():
        raise RobotError("no terminal to confirm the first bend; pass --yes to send without "
                         "asking")
    from tqdm import tqdm

    ends = program.segment_end_ordinals()
    journal = Journal.path_for(args.plan)
    state = Journal(journal).load()
    done_before = 0
    if state is not None and not state.done and not args.restart:
        done_before = sum(1 for e in ends if e <= state.last_acked)
    bar: tqdm | None = None  # made once the robot answered: no bar for a job never begun

    def progress(ordinal: int) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=program.n_segments, initial=done_before, unit="segment",
                       desc="shaping", file=sys.stderr, leave=True,
                       disable=None)  # a bar on a terminal only, not in a pipe or log
        done = sum(1 for e in ends if e <= ordinal)
        if done != bar.n:  # one update per finished segment
            bar.update(done - bar.n)

    def log(msg: str) -> None:
        if bar is None:
            print(f"plan-tip send: {msg}", file=sys.stderr)
        else:
            bar.write(f"plan-tip send: {msg}", file=sys.stderr)

    if closed:
        return _closed_loop(args, program, journal, log)
    try:
        report = send_program(program, lambda: open_port(args.port, args.baud), journal,
                              port_name=args.port, confirm=None if args.yes else _ask,
                              progress=progress, log=log, restart=args.restart,
                              secret=load_secret(getattr(args, "secret_file", None)))
    finally:
        if bar is not None:
            bar.close()
    print(f"done: job {report.job}, {len(program.steps)} steps, "
          f"{len(program.pinch_ids)} pinches, {report.reconnects} reconnect(s)"
          + (f", resumed at step {report.first_ordinal}" if report.resumed else ""))
    print(shaft_line(program))
    _navigation_advice(checked.document)
    return 0


def _navigation_advice(document: dict) -> None:
    """The plan's navigation instructions (plan-tip --objective navigate), in words."""
    nav = document.get("navigation")
    if isinstance(nav, dict) and isinstance(nav.get("instructions"), str):
        print(f"next: {nav['instructions']}")


def _closed_loop_summary(program: Program) -> str:
    """What a closed-loop run of ``program`` would do (its job layout and trims)."""
    from robot._closed_loop import closed_loop_options, slot_layout

    opts = closed_loop_options(program.profile, program.plan.calibration.theta_per_pinch_rad)
    trims = opts.max_trims if opts.trim_theta_rad > 0 else 0
    m = program.profile.hardware_limits().max_pinches
    n = program.plan.commands.n
    level = program.profile.trim_pinch_level
    trim_text = ("no trims (the profile has no [carriage] trim_pinch_level)" if level is None
                 else f"up to {trims} trims per segment at beta {level.beta_deg:g} deg "
                      f"({math.degrees(opts.trim_theta_rad):.3f} deg each on this plan's "
                      "scale)")
    return (f"closed loop: one job of {len(slot_layout(n, m, trims))} step slots "
            f"({n} segments, {m} pinch slots each, {trim_text}); the steps are decided as "
            "the wire is measured, so the table above is the plan the loop starts from")


def _closed_loop(args: argparse.Namespace, program: Program, journal: Path, log) -> int:
    import numpy as np

    from robot._camera import FolderCamera, default_sim_folder
    from robot._closed_loop import send_closed_loop

    if not args.camera:
        raise RobotError("--closed-loop needs --camera sim (the virtual robot) or --camera DIR "
                         "(the folder your camera program answers in)")
    if args.camera == "sim":
        if not args.port.startswith("socket://"):
            raise RobotError("--camera sim works with the virtual robot on socket://HOST:PORT "
                             "(plan-tip firmware-sim --listen HOST:PORT)")
        folder = default_sim_folder(args.port.removeprefix("socket://"))
    else:
        folder = Path(args.camera)
    camera = FolderCamera(folder, timeout_s=args.camera_timeout, sigma_mm=args.camera_sigma,
                          mode=args.camera_mode)
    doc = program.plan.document
    target = np.asarray(doc.get("target_points_mm") or doc["predicted_points_mm"], dtype=float)

    def report(rep) -> None:
        e = rep.posterior.to_dict()
        trims = rep.trims_on_segment
        log(f"segment {rep.segment}: bend {math.degrees(rep.measured_bend_rad):.2f} deg after "
            f"{rep.pinches_on_segment} pinch(es)" + (f" and {trims} trim(s)" if trims else "")
            + (" (bent one pinch short by design: trims finish it)" if rep.from_below else "")
            + f"; wire {e['theta_mean_deg']:.3f} +/- "
            f"{e['theta_sd_deg']:.3f} deg/pinch, spread {e['sigma_p_mean_deg']:.2f} deg; "
            f"predicted RMS {rep.predicted_rms_mm:.3f} mm; re-plan "
            f"{1e3 * rep.replan_time_s:.0f} ms" + ("; one more pinch" if rep.extra_pinch else "")
            + ("" if rep.trim_roll_rad is None
               else f"; trim at roll {math.degrees(rep.trim_roll_rad):.1f} deg")
            + (f"; held to the plan (a {rep.best} would gain {rep.gain_mm2:.3f} +/- "
               f"{rep.gain_sd_mm2:.3f} mm^2: within the noise)" if rep.held else ""))

    rep, job = send_closed_loop(
        program, target, camera, lambda: open_port(args.port, args.baud), journal,
        port_name=args.port, confirm=None if args.yes else _ask, log=log,
        restart=args.restart, secret=load_secret(getattr(args, "secret_file", None)),
        on_report=report)
    done = job.ctrl.executed()
    print(f"done (closed loop): job {rep.job}, {sum(done.counts)} pinches "
          f"(plan {sum(program.plan.commands.counts)}) and {len(job.ctrl.trims)} trim(s), "
          f"{rep.reconnects} reconnect(s); "
          f"wire {math.degrees(job.ctrl.theta_rad):.3f} +/- "
          f"{math.degrees(job.ctrl.posterior.theta_sd_rad):.3f} deg per pinch; counts "
          f"{list(done.counts)}; predicted RMS of the finished tip against the target "
          f"{job.ctrl.reports[-1].predicted_rms_mm:.3f} mm (from the last frame); journal "
          f"{journal}.closed-loop.jsonl")
    print(shaft_line(program))
    return 0
