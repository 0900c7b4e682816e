"""How the store's commands report: a StoreError or an unreachable file as one ``error:`` line
(status 1), and the warnings of a hyperparameter fit; and the parsers of their numeric options
that argparse reports as one line (status 2)."""

from __future__ import annotations

import argparse
import functools
import math
import sys
import warnings
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .skill import Skill

__all__ = ["store_errors", "fit_with_warnings", "print_warnings", "positive_number",
           "nonnegative_integer"]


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


def fit_with_warnings(skill: Skill, **options) -> list:
    """Fit ``skill``'s hyperparameters (``options``: those of
    :meth:`~teachable.Skill.fit_hyperparameters`) and return the warnings the fit raised, for
    :func:`print_warnings` to report once the command has done its work."""
    from .hyperparameters import HyperparameterBoundWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", HyperparameterBoundWarning)
        skill.fit_hyperparameters(**options)
    return caught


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


def positive_number(text: str) -> float:
    """An option's value as a finite number > 0 (``--signal-variance``, ``--length-scale``).

    Raises
    ------
    argparse.ArgumentTypeError
        For text that is not a number, or a number that is not finite and > 0.
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def nonnegative_integer(text: str) -> int:
    """An option's value as an integer >= 0 (``--seed``).

    Raises
    ------
    argparse.ArgumentTypeError
        For text that is not an integer, or a negative one.
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value
