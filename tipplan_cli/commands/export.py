"""``plan-tip export``: write a plan as CSV, LRA/YBC bending table, firmware text or JSON."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from plancore.fileio import write_atomic
from robot import FORMATS, check_plan, compile_plan, export_program, load_profile, read_plan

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
    profile = load_profile(args.profile)
    checked = check_plan(read_plan(args.plan), profile, force=args.force)
    for w in checked.warnings:
        print(f"plan-tip export: warning (--force): {w}", file=sys.stderr)
    text = export_program(compile_plan(checked, profile), args.format)
    if args.out is None:
        sys.stdout.write(text)
    else:
        write_atomic(args.out, text)
        print(f"wrote {args.out} ({args.format})", file=sys.stderr)
    return 0
