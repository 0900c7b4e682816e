"""``teachable store-fit``: the hyperparameters fitted to a store's items, recorded in the
store as a fit event (``--in-place``) or into a new store (``--out``).

    teachable store-fit --store reach.db --in-place                # recorded in reach.db's log
    teachable store-fit --store reach.db --out reach-fitted.db     # a new store, fitted
"""

from __future__ import annotations

import os
from pathlib import Path

from ._cli_reporting import fit_with_warnings, nonnegative_integer, print_warnings, store_errors

__all__ = ["run_fit", "check_fit_target", "add_fit_command"]


@store_errors
def run_fit(args) -> int:
    """Fit the kernel hyperparameters (and the noise) to a store's active items, and record the
    fit in the store itself (``--in-place``) or write the whole log into a new store with it
    (``--out``)."""
    from .store import SkillStore, StoreError

    check_fit_target(args)
    with SkillStore.open(args.store) as store:
        skill = store.build_skill()
        if len(skill) < 2:
            raise StoreError(f"{args.store} has {len(skill)} active item(s): fitting "
                             f"hyperparameters needs at least 2")
        before, kernel_before, noise_before = (skill.log_marginal_likelihood(), skill.kernel_,
                                               skill.noise_)
        caught = fit_with_warnings(skill, fit_noise=not args.keep_noise,
                                   n_restarts=args.restarts, random_state=args.seed)
        after = skill.log_marginal_likelihood()
        if args.in_place:
            event = store.record_fit(skill)
            wrote = f"recorded the fit in {args.store} as event {event}"
        else:
            # The copy is replayed with the fitted settings; a fit in the log would override
            # them from its event on, so the new fit is then also the copy's last event.
            earlier_fits = any(event.kind == "fit" for event in store.history())
            with store.copy_to(args.out, skill.get_config(),
                               fit=skill if earlier_fits else None) as fitted:
                n_events = len(fitted.history())
            wrote = (f"wrote {args.out}: {n_events} events replayed with the fitted settings "
                     f"({args.store} is unchanged)")
    print(f"log marginal likelihood {before:.6g} -> {after:.6g} over {len(skill)} active items")
    print(f"kernel {kernel_before} -> {skill.kernel_}")
    print(f"noise  {noise_before:.6g} -> {skill.noise_:.6g}"
          + (" (kept)" if args.keep_noise else ""))
    print(wrote)
    print_warnings(caught, args.command, skill)
    return 0


def check_fit_target(args) -> None:
    """Refuse before the fit: an ``--out`` that exists, or a store ``--in-place`` cannot
    write."""
    from .store import StoreError

    if args.in_place:
        store = Path(args.store)
        if store.is_file() and not os.access(store, os.W_OK):
            raise StoreError(f"--in-place records the fit into {store}, which this user may "
                             f"not write: make it writable, or write a fitted copy with "
                             f"--out NEW")
        return
    out = Path(args.out)
    if out.exists():
        same = out.resolve() == Path(args.store).resolve()
        raise StoreError(f"--out {out} is the store to fit itself: choose a new file (the fitted "
                         f"store is a copy; {args.store} is left as it is), or record the fit "
                         f"into it with --in-place" if same else
                         f"--out {out} already exists: choose a new file (a store is never "
                         f"overwritten)")


def add_fit_command(subparsers) -> None:
    """Add ``store-fit`` to the CLI."""
    parser = subparsers.add_parser(
        "store-fit", help="fit the kernel hyperparameters to a store's items, recorded in the "
                          "store (--in-place) or into a new store (--out)",
        description="Maximise the log marginal likelihood of a store's active items over the "
                    "kernel's hyperparameters (and the noise). --in-place records the fit in "
                    "the store as an event of its log (one transaction; reopening replays the "
                    "fitted skill). --out writes the whole log (every item, refinement, undo, "
                    "fit and goal, same ids) into a new store with the fitted settings and "
                    "leaves the original as it is.")
    parser.add_argument("--store", required=True, help="the store to fit")
    target = parser.add_mutually_exclusive_group(required=True)
    target.add_argument("--out", help="the new store (must not exist)")
    target.add_argument("--in-place", action="store_true",
                        help="record the fit in the store itself")
    parser.add_argument("--keep-noise", action="store_true",
                        help="keep sigma_s^2, fit only the kernel")
    parser.add_argument("--restarts", type=int, default=0,
                        help="extra optimiser starts from random hyperparameters (default 0)")
    parser.add_argument("--seed", type=nonnegative_integer, default=0,
                        help="seed of those starts (>= 0, default 0)")
    parser.set_defaults(func=run_fit)
