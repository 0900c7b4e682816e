"""How the store's commands report: a StoreError or an unreachable file as one ``error:`` line
(status 1), and the warnings of a hyperparameter fit."""

from __future__ import annotations

import functools
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .skill import Skill

__all__ = ["store_errors", "print_warnings"]


def store_errors(command):
    """Report a StoreError as one line on stderr and exit status 1, like the CLI's ValueErrors."""
    @functools.wraps(command)
    def wrapper(args) -> int:
        from .store import StoreError

        try:
            return command(args)
        except StoreError as error:
            print(f"teachable {args.command}: error: {error}", file=sys.stderr)
            return 1
        except OSError as error:        # e.g. a file given that cannot be read
            where = f" {error.filename}" if error.filename else ""
            print(f"teachable {args.command}: error: cannot use{where}: "
                  f"{error.strerror or error}", file=sys.stderr)
            return 1
    return wrapper


def print_warnings(caught, command: str, skill: Skill) -> None:
    from .hyperparameters import HyperparameterBoundWarning

    said = False
    for warning in caught:
        if issubclass(warning.category, HyperparameterBoundWarning):
            print(f"teachable {command}: warning: {warning.message}", file=sys.stderr)
            said = said or "safety gate" in str(warning.message)
    if skill.untrusted_fit_ and not said:
        print(f"teachable {command}: warning: the safety gate will not trust this fit "
              f"({'; '.join(skill.untrusted_fit_)}): nothing runs at full speed and no goal is "
              f"certain until a fit ends inside its bounds (fit again with more "
              f"demonstrations, or fix those hyperparameters)", file=sys.stderr)
