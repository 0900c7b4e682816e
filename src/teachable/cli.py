"""The ``teachable`` command line.

Sub-commands live with the part they drive; each module in :data:`COMMAND_MODULES` has a
``register(subparsers)`` function that adds its sub-command(s) with ``set_defaults(func=...)``.
The thesis' reproduction is a package of its own (``reproduction/`` in the repository,
``teachable-reproduction``); when it is installed, its sub-commands (:data:`REPRODUCTION_COMMANDS`)
join these, and when it is not, they say how to install it.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from . import __version__

#: Modules contributing sub-commands (imported lazily so that optional extras stay optional).
COMMAND_MODULES = [
    "teachable.demo",
    "teachable.store_cli",
    "teachable.web.cli",
]
#: The reproduction's module that registers its sub-commands, and their names.
REPRODUCTION_MODULE = "teachable_reproduction.cli"
REPRODUCTION_COMMANDS = ("experiment", "reproduce")
#: What a reproduction sub-command says when the reproduction is not installed.
REPRODUCTION_MISSING = ("expected the thesis' reproduction (teachable-reproduction) to be "
                        "installed, got none; from a clone: pip install -e reproduction, or run "
                        "bash scripts/reproduce.sh")


def _reproduction_missing(args) -> int:
    raise ImportError(REPRODUCTION_MISSING)


def _register_reproduction(subparsers) -> None:
    """The reproduction's sub-commands: its own when installed, else ones that name it."""
    if importlib.util.find_spec(REPRODUCTION_MODULE.split(".")[0]) is not None:
        importlib.import_module(REPRODUCTION_MODULE).register(subparsers)
        return
    for name in REPRODUCTION_COMMANDS:
        # no option prefix: every argument (--quick too) is taken as given, then refused
        parser = subparsers.add_parser(name, prefix_chars="\0", add_help=False,
                                       help="(needs teachable-reproduction: pip install -e "
                                            "reproduction)")
        parser.add_argument("arguments", nargs="*")
        parser.set_defaults(func=_reproduction_missing)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="teachable",
        description="Teach a robot a movement skill from a few demonstrations, with uncertainty.")
    parser.add_argument("--version", action="version", version=f"teachable {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    _register_reproduction(subparsers)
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
    except MemoryError as error:    # e.g. settings far too large for this machine
        print(f"teachable {args.command}: error: out of memory"
              + (f": {error}" if str(error) else ""), file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
