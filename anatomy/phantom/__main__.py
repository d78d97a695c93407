"""``python -m anatomy.phantom --out anatomy/data``: regenerate the bundled phantom files."""

from __future__ import annotations

import argparse
import sys

from ._layout import PCOM_VARIANTS, SIPHON_TYPES, cow_layout


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m anatomy.phantom",
                                description="Build the Circle of Willis phantom: cow.stl, "
                                            "cow.mrk.json, cow_centerlines_exact.csv")
    p.add_argument("--out", required=True, help="output folder (anatomy/data for the bundle)")
    p.add_argument("--siphon", choices=SIPHON_TYPES, default="U", help="siphon shape")
    p.add_argument("--genu-radius", type=float, default=None, metavar="MM",
                   help="anterior genu bend radius, mm (default per siphon type)")
    p.add_argument("--pcom", choices=PCOM_VARIANTS, default="normal", help="PComm variant")
    args = p.parse_args(argv)
    from ._build import build_phantom  # noqa: PLC0415

    try:
        layout = cow_layout(args.siphon, args.genu_radius, args.pcom)
        paths = build_phantom(args.out, layout)
    except (ValueError, RuntimeError) as exc:  # bad geometry parameters, no manifold3d
        print(f"python -m anatomy.phantom: error: {exc}", file=sys.stderr)
        return 2
    for kind, path in paths.items():
        print(f"{kind:9s} {path}  ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
