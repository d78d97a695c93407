"""``plan-tip export``: write a plan as CSV, LRA/YBC bending table, firmware text or JSON."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from plancore.fileio import write_atomic
from robot import FORMATS, check_plan, compile_plan, export_program, load_profile, read_plan
from tipplan_cli.outfolder import OutputFolderError, check_output_file, remove_stale_temps

NAME = "export"
HELP = "export a plan: csv, lra/ybc bending table, firmware command text, or sealed json"
EXAMPLES = """\
  plan-tip export plan.json --format csv
  plan-tip export plan.json --format firmware --out plan.fw.txt"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan", type=Path, help="sealed plan JSON")
    p.add_argument("--format", required=True, choices=sorted(FORMATS),
                   help="; ".join(f"{f.name}: {f.description}" for f in FORMATS.values()))
    p.add_argument("--out", type=Path, metavar="FILE", help="output file (default: stdout)")
    p.add_argument("--profile", type=Path, metavar="FILE",
                   help="robot profile TOML (default: the shipped paper-bench profile)")
    p.add_argument("--force", action="store_true",
                   help="export a plan made for another profile or calibration")


def run(args: argparse.Namespace) -> int:
    if args.out is not None:  # before any work: a folder, the plan itself, unwritable
        check_output_file(args.out, protect=[args.plan])
    profile = load_profile(args.profile)
    checked = check_plan(read_plan(args.plan), profile, force=args.force)
    for w in checked.warnings:
        print(f"plan-tip export: warning (--force): {w}", file=sys.stderr)
    text = export_program(compile_plan(checked, profile), args.format)
    if args.out is None:
        sys.stdout.write(text)
    else:
        remove_stale_temps(args.out.parent, [args.out.name])  # left by a killed export
        try:
            write_atomic(args.out, text)
        except OSError as exc:
            raise OutputFolderError(f"--out {args.out}: cannot write ({exc.strerror})") from None
        print(f"wrote {args.out} ({args.format})", file=sys.stderr)
    return 0
