"""The ``teachable`` command line.

Sub-commands live with the part they drive; each module in :data:`COMMAND_MODULES` has a
``register(subparsers)`` function that adds its sub-command(s) with ``set_defaults(func=...)``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__

#: Modules contributing sub-commands (imported lazily so that optional extras stay optional).
COMMAND_MODULES = [
    "teachable.demo",
    "teachable.experiments.cli",
    "teachable.store_cli",
    "teachable.web.cli",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="teachable",
        description="Teach a robot a movement skill from a few demonstrations, with uncertainty.")
    parser.add_argument("--version", action="version", version=f"teachable {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, ImportError, OSError) as error:   # OSError: e.g. permission denied
        print(f"teachable {args.command}: error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
