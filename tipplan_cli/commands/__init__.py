"""One module per ``plan-tip`` subcommand.

Each module defines ``NAME`` (the subcommand), ``HELP`` (one line), ``EXAMPLES``
(text shown under ``--help``), ``add_arguments(parser)`` and ``run(args) -> int``.
:mod:`tipplan_cli.main` discovers them; ``plan`` is the default subcommand.
"""
