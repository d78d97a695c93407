"""Entry point of ``plan-tip``: subcommand discovery, dispatch and user-error handling.

``plan-tip [plan options]`` runs the default ``plan`` subcommand; ``plan-tip NAME ...``
runs another. Errors caused by input (:class:`plancore.TipplanError`) print one line
on stderr and exit with status 2; nothing is half-written by then (commands write
their outputs atomically).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
from collections.abc import Sequence
from types import ModuleType

from plancore import TipplanError

from . import commands as _commands_pkg

DEFAULT_COMMAND = "plan"
# order in --help; modules not listed here follow alphabetically
_ORDER = ("plan", "calibrate", "ports", "export", "send", "firmware-sim", "bench")
EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


def _discover() -> dict[str, ModuleType]:
    found: dict[str, ModuleType] = {}
    for info in pkgutil.iter_modules(_commands_pkg.__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{_commands_pkg.__name__}.{info.name}")
        if hasattr(module, "NAME") and hasattr(module, "run"):
            found[module.NAME] = module
    rank = {name: i for i, name in enumerate(_ORDER)}
    return dict(sorted(found.items(), key=lambda kv: (rank.get(kv[0], len(rank)), kv[0])))


def build_parser(modules: dict[str, ModuleType]) -> argparse.ArgumentParser:
    lines = [f"  plan-tip {name:<13} {getattr(m, 'HELP', '')}" for name, m in modules.items()]
    examples = "\n".join(
        getattr(m, "EXAMPLES", "").rstrip() for m in modules.values() if getattr(m, "EXAMPLES", "")
    )
    parser = argparse.ArgumentParser(
        prog="plan-tip",
        description="Plan guidewire tip shapes for the roll-bend-advance shaping robot.\n"
        "Without a subcommand, 'plan' runs. Units: mm inside; angles in degrees on the "
        "command line.",
        epilog="commands:\n" + "\n".join(lines) + "\n\nexamples:\n" + examples
        + "\n\nexit status: 0 ok; 2 bad input, a broken file or a lost link (one line on "
        "stderr, nothing half-written); 3 (plan) planned and written, but the tip penetrates "
        "the vessel wall, so --send refuses it unless --force"
        + "\n\n'plan-tip COMMAND --help' shows the options of one command.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in modules.items():
        p = sub.add_parser(
            name, help=getattr(module, "HELP", ""),
            description=getattr(module, "HELP", ""),
            epilog=("examples:\n" + module.EXAMPLES) if getattr(module, "EXAMPLES", "") else None,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``plan-tip``; returns the process exit status."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    modules = _discover()
    parser = build_parser(modules)
    wants_top_help = not args_in or args_in[0] in ("-h", "--help")
    if not wants_top_help and args_in[0] not in modules and DEFAULT_COMMAND in modules:
        args_in.insert(0, DEFAULT_COMMAND)
    if not args_in and DEFAULT_COMMAND in modules:
        args_in = [DEFAULT_COMMAND]
    args = parser.parse_args(args_in)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(modules[args.command].run(args) or 0)
    except TipplanError as exc:
        print(f"plan-tip {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(f"plan-tip {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def cli() -> None:
    """The ``plan-tip`` program: :func:`main`, then exit without tearing the interpreter
    down.

    Everything the run writes is closed by then (files are written atomically, the
    output folder's manifest last); freeing the planner's compiled solvers, numba and
    matplotlib object by object at exit costs about a second of CPU for nothing. Tests
    and Python callers use :func:`main`, which returns.
    """
    try:
        code = main()
    except SystemExit as exc:  # argparse's --help and usage errors
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        if exc.code is not None and not isinstance(exc.code, int):
            print(exc.code, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    cli()
