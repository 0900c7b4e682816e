"""``teachable import`` (:mod:`teachable.store_import_cli`), ``teachable export``, ``teachable
store-info`` and ``teachable store-fit`` (:mod:`teachable.store_fit_cli`): the skill store from
the command line.

    teachable import demos.csv more.npz --store reach.db       # creates reach.db if missing
    teachable import real:scoop --store scoop.db                # fitted, calibrated model
    teachable export --store reach.db --context 0.5 0.2 --out plan.json --duration 4
    teachable store-info --store reach.db
    teachable store-fit --store reach.db --in-place               # a fit, recorded in the log
"""

from __future__ import annotations

import sys
from pathlib import Path

from ._cli_reporting import store_errors
from .robot_io import cli as robot_cli
from .store_fit_cli import add_fit_command
from .store_import_cli import add_import_command

__all__ = ["run_export", "run_info", "register"]


@store_errors
def run_export(args) -> int:
    from .io import export_prediction_csv, export_prediction_json
    from .store import SkillStore
    from .store._database import unreachable

    timed = robot_cli.run_export(args)      # --format ros2-bag | ros2-goal
    if timed is not None:
        return timed
    out = Path(args.out)
    writers = {".csv": export_prediction_csv, ".json": export_prediction_json}
    if out.suffix.lower() not in writers:
        raise ValueError(f"Expected --out ending in .csv or .json, got {out}")
    with SkillStore.open(args.store) as store:
        if len(store) == 0:
            print(f"teachable export: warning: {args.store} has no active demonstration; "
                  f"writing the prior prediction", file=sys.stderr)
        skill = store.skill
        prediction = skill.predict(args.context)
        if len(store) and "fitted" not in store.config:
            print(f"teachable export: warning: {args.store}'s hyperparameters were never fitted "
                  f"to its items (teachable store-fit writes a fitted copy)", file=sys.stderr)
    dims = skill.dim_names if args.dims is None else _dims_option(args.dims, skill.n_dims)
    try:
        writers[out.suffix.lower()](prediction, out, duration=args.duration, dim_names=dims)
    except OSError as error:
        raise ValueError(f"cannot write --out {out}: {unreachable(out, error)}") from None
    print(f"wrote {out} (uncertainty {prediction.uncertainty:.4g} at context "
          f"{prediction.context.tolist()})")
    return 0


def _dims_option(text: str, n_dims: int | None) -> list[str]:
    """``--dims``: ``n_dims`` distinct non-empty comma-separated names (any number while the
    store holds no demonstration, whose dimensions are not known yet)."""
    names = [name.strip() for name in text.split(",")]
    if (not all(names) or len(set(names)) != len(names)
            or (n_dims is not None and len(names) != n_dims)):
        count = "" if n_dims is None else f"{n_dims} "
        raise ValueError(f"Expected --dims with {count}distinct non-empty comma-separated "
                         f"names (one per dimension of the store's trajectories), got "
                         f"{text!r}")
    return names


@store_errors
def run_info(args) -> int:
    from .store import SkillStore

    with SkillStore.open(args.store, recover=args.verify) as store:
        config = store.config
        history = store.history()
        records = [event for event in history if event.kind == "record"]
        active = set(store.item_ids)
        meta = store.meta
        print(f"store        {store.path} ({_format_line(meta)}, created "
              f"{meta['created']} by {meta['created_by']}, integrity "
              f"{store.integrity_check()})")
        print(f"checksums    {_checksums_line(store.verification)}")
        print(f"skill        n_basis={config['n_basis']} n_steps={config['n_steps']} "
              f"ridge={config['ridge']:g} noise={config['noise']:g} "
              f"promp_noise={config['promp_noise']:g} prior_mean={config['prior_mean']} "
              f"weight_covariance={config.get('weight_covariance', 'isotropic')} "
              f"normalize={config.get('normalize', False)}"
              + (f" context_phase={config['context_phase']}"
                 if config.get("context_phase") is not None else "")
              + (f" prior_correlation={config['prior_correlation']:g}"
                 if config.get("prior_correlation") else ""))
        fits = [event.id for event in history if event.kind == "fit"]
        skill = store.skill
        print(f"kernel       {skill.kernel_}" + (
            f" (fitted; noise_ {skill.noise_:.3g}"
            + (f"; by event {fits[-1]})" if fits else ")") if skill.fitted_
            else " (as given, never fitted)"))
        if skill.fitted_:
            print("trust        " + ("the gate may certify with this fit" if not
                                     skill.untrusted_fit_ else "the gate certifies nothing: "
                                     + "; ".join(skill.untrusted_fit_)))
        print(f"shapes       context {store.n_context_dims}, trajectory dims {store.n_dims}"
              + (f" ({config['space']})" if "space" in config else ""))
        print(f"items        {len(active)} active of {len(records)} recorded; "
              + ", ".join(f"{source} {sum(1 for e in records if e.source == source)}"
                          for source in ("human", "refinement", "exploration")))
        print(f"events       {len(history)} ({len(history) - len(records) - len(fits)} undo, "
              f"{len(fits)} fit); next undo: "
              f"{_item_or_none(store.undoable)}, next redo: {_item_or_none(store.redoable)}")
        goals = store.goals()
        print(f"goals        {len(goals)} (a teaching page's goal set)" if store.goals_written
              else "goals        none stored (a page uses its defaults until they are edited)")
        for event in history[-args.last:] if args.last else []:
            state = "active" if event.id in active else ""
            print(f"  {event.created}  {event.describe()} {state}".rstrip())
        damage = store.verification.damage
    for problem in damage:
        print(f"teachable store-info: damaged: {problem.describe()}", file=sys.stderr)
    if damage:
        print(f"teachable store-info: {args.store} is damaged: {len(damage)} record(s) do not "
              f"match their checksums; what is shown above is the log before the first "
              f"damaged record", file=sys.stderr)
    return 1 if damage else 0


def _format_line(meta: dict) -> str:
    """The store's format, and since when, if it was migrated to it."""
    since = [(version, meta[f"format_{version}_since"]) for version in (3, 2)
             if f"format_{version}_since" in meta]
    if not since:
        return f"format {meta['format_version']}"
    return (f"format {since[0][0]}, migrated from format {meta['format_version']} on "
            f"{since[0][1]}")


def _checksums_line(report) -> str:
    if not report.chained:
        return "none (a format-1 store: it gets them when it is next opened for writing)"
    if report.ok:
        return f"ok ({report.n_checked} rows, each chained to the one before)"
    good = [f"{name} {report.good[table]}" if report.good[table] else f"no {name}"
            for table, name in (("events", "event"), ("goals", "goal event"))]
    return f"DAMAGED: {len(report.damage)} record(s); intact up to {good[0]} and {good[1]}"


def _item_or_none(item_id: int | None) -> str:
    return "none" if item_id is None else f"item {item_id}"


def register(subparsers) -> None:
    """Add ``import`` (:mod:`teachable.store_import_cli`), ``export``, ``store-fit``
    (:mod:`teachable.store_fit_cli`) and ``store-info`` to the CLI."""
    add_import_command(subparsers)
    _register_export(subparsers)
    add_fit_command(subparsers)
    _register_info(subparsers)


def _register_export(subparsers) -> None:
    parser = subparsers.add_parser(
        "export", help="write the predicted trajectory for a context as CSV, JSON, a ROS 2 "
                       "bag or a FollowJointTrajectory goal",
        description="Predict the trajectory for a context from a skill store and write it for "
                    "a robot controller: as CSV or JSON (columns and keys: docs/store.md), or, "
                    "timed within joint limits, as a ROS 2 bag (--format ros2-bag) or a "
                    "FollowJointTrajectory goal (--format ros2-goal; docs/robots.md).")
    parser.add_argument("--store", required=True, help="the skill store to predict from (an "
                                                       "SQLite file, e.g. one teachable import "
                                                       "wrote)")
    parser.add_argument("--context", type=float, nargs="+", required=True, metavar="C",
                        help="the context to predict for: one number per context dimension "
                             "of the store")
    parser.add_argument("--out", required=True,
                        help="the file to write: .csv or .json (overwritten if it exists); "
                             "a .mcap file or a bag folder for ros2-bag (never overwritten); "
                             "a .yaml file for ros2-goal")
    parser.add_argument("--duration", type=float, default=None,
                        help="seconds the movement takes (adds a time column)")
    parser.add_argument("--dims", default=None,
                        help="comma-separated dimension names (default: the store's, e.g. "
                             "px,py,pz of real data, else x0,x1,..)")
    robot_cli.add_export_arguments(parser)
    parser.set_defaults(func=run_export)


def _register_info(subparsers) -> None:
    parser = subparsers.add_parser(
        "store-info", help="summarise a skill store",
        description="Summarise a skill store. Opening it checks every record against its "
                    "checksum; a damaged store is refused unless --verify is given, which "
                    "lists every damaged record and shows the log before the first one "
                    "(read-only; exit status 1 when anything is damaged).")
    parser.add_argument("--store", required=True)
    parser.add_argument("--verify", action="store_true",
                        help="check every record's checksum and list the damaged ones")
    parser.add_argument("--last", type=int, default=10,
                        help="show the last N events (default 10, 0 for none)")
    parser.set_defaults(func=run_info)

