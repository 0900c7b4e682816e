"""``teachable import``: demonstrations from files, real tasks and robot data recorded into a
skill store, all of them or none, and the store's skill fitted to them.

    teachable import demos.csv more.npz --store reach.db       # creates reach.db if missing
    teachable import real:scoop --store scoop.db                # fitted, calibrated model
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._cli_reporting import (
    fit_with_warnings,
    nonnegative_integer,
    positive_number,
    print_warnings,
    store_errors,
)
from ._progress import tqdm
from .robot_io import cli as robot_cli

if TYPE_CHECKING:
    from .io import RawDemonstration
    from .skill import Skill
    from .store import SkillStore

__all__ = ["run_import", "add_import_command", "MODELS"]

#: Skill settings of ``teachable import`` (used only when it creates the store).
_SETTINGS = {
    "n_basis": (int, "basis functions per dimension (default 15; the thesis model 5)"),
    "n_steps": (int, "phase samples of every trajectory (default 100; the thesis model 50)"),
    "ridge": (float, "ridge factor of the weight regression (default 1e-4)"),
    "noise": (float, "sigma_s^2, the weights' observation noise (default 1e-4)"),
    "promp_noise": (float, "sigma_ProMP^2 (default 1e-4)"),
    "signal_variance": (positive_number,
                        "sigma_k^2 of the squared-exponential kernel (> 0, default 1)"),
    "length_scale": (positive_number, "l (> 0) of the kernel, in context units (standard "
                                      "deviations of the contexts for the calibrated model; "
                                      "default 1)"),
    "prior_correlation": (float, "rho in [0, 1) of the calibrated model's prior: the "
                                 "correlation of neighbouring basis functions' weights "
                                 "(default 0.95 where the contexts are the end points, else 0)"),
}

#: The models ``teachable import`` can create a store with.
MODELS = ("calibrated", "thesis")


def _real_task(name: str) -> list[RawDemonstration]:
    """The demonstrations of the vendored real task ``name`` (``real:scoop``)."""
    from .io import load_real_task

    return load_real_task(name)


#: Import sources named by a prefix (``real:scoop``): prefix -> reader of the rest of the name.
SOURCE_READERS = {"real:": _real_task}


def _load(source: str, args=None) -> list[RawDemonstration]:
    """The demonstrations of one FILE argument: a robot recording (a ROS bag, a LeRobot
    dataset, a robomimic file), a prefixed source or a file."""
    from .io import load_demonstrations

    robot = None if args is None else robot_cli.load_source(source, args)
    if robot is not None:
        return robot
    for prefix, read in SOURCE_READERS.items():
        if source.startswith(prefix):
            return read(source[len(prefix):])
    return load_demonstrations(source)


def _context_of(demo: RawDemonstration, how: str, n_dims: int | None):
    """The context ``how`` says (``--context``); from the start or the end sample its first
    ``n_dims`` dimensions, by default all of a position trajectory and the position (px, py,
    pz) of a pose."""
    from .pose_io import space_of_columns

    if how == "auto":
        how = "file" if demo.context is not None else "start"
    if how == "file":
        if demo.context is None:
            raise ValueError(f"Expected a context in the file for demo {demo.label!r} (c0.. "
                             f"columns or 'contexts'), got none: use --context start|end")
        return demo.context
    if n_dims is None and space_of_columns(demo.dim_names) is not None:
        n_dims = 3
    return demo.start(n_dims) if how == "start" else demo.end(n_dims)


def _skill_config(args, exists: bool, items: list) -> dict | None:
    """The settings of a new store: the calibrated model (learned weight covariance,
    standardized units, an ARD kernel, predictions through the context where it is the start
    or the end position, and where it is the end the prior's basis-function correlation
    :data:`~teachable.gp.coregionalization.GOAL_PRIOR_CORRELATION`) or the thesis' (isotropic,
    data units)."""
    from ._config import check_basis_size
    from .gp.coregionalization import GOAL_PRIOR_CORRELATION
    from .gp.kernels import squared_exponential
    from .gp.numpy_kernels import RBF, ConstantKernel
    from .pose_io import space_of_columns
    from .skill import Skill

    given = {name: getattr(args, name) for name in _SETTINGS if getattr(args, name) is not None}
    if args.prior_mean is not None:
        given["prior_mean"] = args.prior_mean
    if exists:
        if given:
            raise ValueError(f"Expected no skill settings for the existing store {args.store} "
                             f"(they are fixed when a store is created), got "
                             f"{sorted(given)}")
        return None
    # Refused before a skill of that size is built, by the options' names (a default size
    # is within the bounds, and so is one given size with the other's default).
    check_basis_size(given.get("n_basis"), given.get("n_steps"), ("--n-basis", "--n-steps"))
    signal, length = given.pop("signal_variance", 1.0), given.pop("length_scale", 1.0)
    names = {demo.dim_names for _, demo, _ in items}
    dim_names = names.pop() if len(names) == 1 else None
    given["space"] = space_of_columns(dim_names) or "position"    # px..qz: a pose skill
    if args.model == "thesis":
        return Skill(kernel=squared_exponential(signal, length), dim_names=dim_names,
                     **given).get_config()
    n_context = items[0][2].size
    phase = _context_phase(items)
    settings = {"n_basis": 15, "n_steps": 100, "weight_covariance": "learned",
                "normalize": True, "context_phase": phase,
                "prior_correlation": GOAL_PRIOR_CORRELATION if phase == 1.0 else 0.0, **given}
    return Skill(kernel=ConstantKernel(signal) * RBF(np.full(n_context, length)),
                 dim_names=dim_names, **settings).get_config()


def _context_phase(items: list) -> float | None:
    """0 if every context is its demonstration's start position (leading dimensions), 1 if it
    is the end, else None."""
    for phase, row in ((0.0, 0), (1.0, -1)):
        if all(context.size <= demo.n_dims
               and np.allclose(context, demo.trajectory[row, :context.size], rtol=0, atol=1e-12)
               for _, demo, context in items):
            return phase
    return None


def _fingerprint(context, trajectory, times) -> str:
    digest = hashlib.sha256(np.ascontiguousarray(context, float).tobytes())
    digest.update(np.ascontiguousarray(trajectory, float).tobytes())
    if times is not None:
        digest.update(np.ascontiguousarray(times, float).tobytes())
    return digest.hexdigest()


def _check_duplicates(store: SkillStore | None, items: list) -> None:
    """Refuse an item already in the store (None: a new one) or twice in this import:
    importing a file twice would silently double its demonstrations."""
    held = {_fingerprint(item.context, item.trajectory, item.times): item.id
            for item in ([] if store is None else store.items(active_only=False))}
    seen: dict[str, str] = {}
    for source, demo, context in items:
        key = _fingerprint(context, demo.trajectory, demo.times)
        if key in held:
            raise ValueError(f"Expected new demonstrations, got {demo.label!r} of {source}, "
                             f"already in {store.path.name} as item {held[key]} (pass "
                             f"--allow-duplicates to record it again)")
        if key in seen:
            raise ValueError(f"Expected distinct demonstrations, got {demo.label!r} of {source} "
                             f"twice (also {seen[key]}); pass --allow-duplicates to keep both")
        seen[key] = f"{demo.label!r} of {source}"


def _checked_skill(skill: Skill, items: list) -> Skill:
    """``skill`` with every item added, the check the store repeats when it records them; a
    refused item is named (and nothing is recorded)."""
    for source, demo, context in tqdm(items, desc="checking", unit="demo", disable=None):
        try:
            skill.add_demonstration(context, demo.trajectory, demo.times)
        except ValueError as error:
            raise ValueError(f"the skill refuses demo {demo.label!r} of {source}, so nothing "
                             f"is recorded: {error}") from None
    return skill


def _fit(skill: Skill, args):
    """Fit ``skill``'s hyperparameters to the demonstrations it holds (``--restarts``,
    ``--seed``); returns the function that reports the fit: each hyperparameter that ends at
    a bound as a warning, a fit the safety gate does not trust, and the fit itself."""
    caught = fit_with_warnings(skill, n_restarts=args.restarts, random_state=args.seed)

    def report() -> None:
        print_warnings(caught, args.command, skill)
        print(f"fitted to {len(skill)} demonstrations: kernel_ {skill.kernel_}, noise_ "
              f"{skill.noise_:.3g}")
    return report


def _record_with_fit(store: SkillStore, items: list, args) -> tuple[list[int], int | None]:
    """Record the items into an existing store and refit its skill to all its active items
    (these included), as the import that created a store fits it: when the store's skill
    holds a fit (from an import or ``teachable store-fit``) or held fewer than 2 items, so
    that none could be fitted, and ``--no-fit`` is not given. A store of 2 or more items that
    never fitted keeps its hyperparameters as given, and a stale fit kept with
    ``--no-fit`` is warned about, each with the command that fits it.

    The fit is computed before anything is written, so a refused item or a failed fit
    records nothing; the items and the fit event are then two transactions, and the fit is
    reported once both are in. Returns the items' ids and the fit event's id (None: no fit).
    """
    skill = _checked_skill(store.build_skill(), items)
    n_before, was_fitted = len(skill) - len(items), skill.fitted_
    refit = len(skill) >= 2 and not args.no_fit and (was_fitted or n_before < 2)
    report = _fit(skill, args) if refit else None
    ids = _record(store, items, args)
    if report is None:
        if len(skill) >= 2 and (was_fitted or not args.no_fit):
            held = ("its fit is from before these items (--no-fit)" if was_fitted else
                    f"its hyperparameters are as given, never fitted to its {n_before} "
                    f"items (a store created without a fit), and stay so")
            print(f"teachable import: warning: {store.path.name}: {held}; fit them to all "
                  f"{len(skill)} with teachable store-fit --store {store.path} --in-place",
                  file=sys.stderr)
        return ids, None
    try:
        event = store.record_fit(skill)
    except ValueError as error:
        raise ValueError(f"recorded items {ids[0]}..{ids[-1]} in {store.path}, but the store "
                         f"refuses their fit ({error}): fit it with teachable store-fit "
                         f"--store {store.path} --in-place") from None
    report()
    return ids, event


@store_errors
def run_import(args) -> int:
    """Record the files' demonstrations into the store, all of them or none: every one is
    read and checked by the skill first, then they are recorded in one transaction (into a new
    store: one that appears only once they are all in).

    Unless ``--no-fit``, the hyperparameters are fitted to the store's active items once at
    least 2 are in: those of a new store are its settings; an existing store's fitted skill
    is refitted to all its active items and the fit recorded as a fit event after the items
    (:func:`_record_with_fit`), so its fit and the gate's trust in it follow what it holds."""
    from .skill import Skill
    from .store import SkillStore, StoreError
    from .store._database import unreachable

    store_path = Path(args.store)
    try:
        exists = store_path.exists()
    except OSError as error:
        raise StoreError(f"cannot reach the skill store {store_path}: "
                         f"{unreachable(store_path, error)}") from None
    items = _read_items(args)
    config = _skill_config(args, exists, items)
    if config is not None:
        if not args.allow_duplicates:
            _check_duplicates(None, items)
        skill = _checked_skill(Skill.from_config(config), items)
        if len(items) >= 2 and not args.no_fit:
            _fit(skill, args)()
            config = skill.get_config()
        with SkillStore.create(store_path, config,
                               fill=lambda store: _record(store, items, args)) as store:
            ids, n_active = [item.id for item in store.items(active_only=False)], len(store)
        fit_event = None
    else:
        with SkillStore.open(store_path) as store:
            _check_fits_store(store, items, args)
            ids, fit_event = _record_with_fit(store, items, args)
            n_active = len(store)
    print(f"{'added to' if exists else 'created'} {store_path}: recorded {len(ids)} items "
          f"(ids {ids[0]}..{ids[-1]}); the skill has {n_active} demonstrations"
          + ("" if fit_event is None else f"; the fit to them is event {fit_event}"))
    return 0


def _read_items(args) -> list:
    """``(source, demo, context)`` of every demonstration of the files, of one shape."""
    demonstrations = []
    for source in tqdm(args.files, desc="reading", unit="file", disable=None):
        demonstrations += [(source, demo) for demo in _load(source, args)]
    if not demonstrations:
        raise ValueError(f"Expected at least one demonstration in {', '.join(args.files)}, "
                         f"got none")
    demonstrations = robot_cli.with_context_values(demonstrations, args)
    _check_context_dims(args.context_dims, demonstrations)
    items = [(source, demo, _context_of(demo, args.context, args.context_dims))
             for source, demo in demonstrations]
    first_source, first, first_context = items[0]
    for source, demo, context in items:
        if demo.n_dims != first.n_dims or context.shape != first_context.shape:
            raise ValueError(f"Expected every demonstration with {first.n_dims} dims and a "
                             f"context of size {first_context.size} (like {first.label!r} of "
                             f"{first_source}), got {demo.n_dims} and {context.size} for "
                             f"{demo.label!r} of {source}")
    return items


def _check_context_dims(context_dims: int | None, demonstrations: list) -> None:
    """Refuse a ``--context-dims`` K outside 1 .. D, D the fewest dimensions of the
    demonstrations' trajectories."""
    if context_dims is None:
        return
    n_dims = min(demo.n_dims for _, demo in demonstrations)
    if not 1 <= context_dims <= n_dims:
        raise ValueError(f"Expected --context-dims in [1, {n_dims}] (the first K of the "
                         f"trajectories' {n_dims} dimensions), got {context_dims}")


def _check_fits_store(store: SkillStore, items: list, args) -> None:
    """Refuse items the existing store already holds, or of other shapes than its items."""
    if not args.allow_duplicates:
        _check_duplicates(store, items)
    _, first, first_context = items[0]
    if store.n_dims is not None and (store.n_dims, store.n_context_dims) != (
            first.n_dims, first_context.size):
        raise ValueError(f"Expected demonstrations with {store.n_dims} dims and contexts of "
                         f"size {store.n_context_dims} like those in {store.path}, got "
                         f"{first.n_dims} and {first_context.size}")


def _record(store: SkillStore, items: list, args) -> list[int]:
    """Record the items in one transaction (all or none); their ids."""
    return store.record_demonstrations(
        [(context, demo.trajectory, demo.times) for _, demo, context in items],
        source=args.source)


def add_import_command(subparsers) -> None:
    """Add ``import`` to the CLI."""
    parser = subparsers.add_parser(
        "import", help="record demonstrations from CSV/NPZ/NPY files, ROS bags, LeRobot or "
                       "robomimic data (or real:TASK) into a skill store",
        description="Record demonstrations into a skill store (created if missing). FILE is a "
                    ".csv, .npz or .npy file (formats: docs/store.md), a ROS bag (a rosbag2 "
                    "folder, .mcap, .db3 or ROS 1 .bag; needs --topic), a LeRobot dataset "
                    "folder, a robomimic .hdf5 file (docs/robots.md) or real:TASK for a "
                    "vendored real task (e.g. real:scoop, real:h).")
    parser.add_argument("files", nargs="+", metavar="FILE")
    parser.add_argument("--store", required=True, help="the store (an SQLite file)")
    parser.add_argument("--context", choices=("auto", "file", "start", "end"), default="auto",
                        help="context of each demonstration: the file's (c0.. columns / "
                             "'contexts'), the first or the last sample; auto = the file's if "
                             "it has them, else the start (default)")
    parser.add_argument("--context-dims", type=int, default=None,
                        help="with start/end: use the first K dimensions (default all; "
                             "of a pose the position px, py, pz)")
    parser.add_argument("--source", choices=("human", "exploration"), default="human",
                        help="who produced the demonstrations: a person (human, default) or "
                             "the robot exploring on its own (exploration)")
    parser.add_argument("--allow-duplicates", action="store_true",
                        help="record a demonstration even if the store already holds it")
    fit = parser.add_argument_group(
        "the fit", "An import fits the hyperparameters to the store's active items once it "
                   "holds at least 2: a new store's settings; an existing store's fit, "
                   "recorded as a fit event after the items (as teachable store-fit "
                   "--in-place records one), unless the store holds 2 or more items, never "
                   "fitted (created with --no-fit), whose hyperparameters stay as "
                   "given.")
    fit.add_argument("--no-fit", action="store_true",
                     help="keep the hyperparameters (a new store's as given, an existing "
                          "store's as they are) instead of fitting them")
    fit.add_argument("--restarts", type=int, default=2,
                     help="extra optimiser starts of the fit (default 2)")
    fit.add_argument("--seed", type=nonnegative_integer, default=0,
                     help="seed of those starts (>= 0, default 0)")
    group = parser.add_argument_group("skill settings (only when the store is created)")
    group.add_argument("--model", choices=MODELS, default="calibrated",
                       help="calibrated (default): learned weight covariance, standardized "
                            "units, an ARD kernel, predictions through the context when it is "
                            "the start or end position, hyperparameters fitted to the imported "
                            "items; thesis: the thesis' isotropic model in data units")
    for name, (kind, text) in _SETTINGS.items():
        group.add_argument(f"--{name.replace('_', '-')}", type=kind, default=None, help=text)
    group.add_argument("--prior-mean", choices=("zero", "mean"), default=None,
                       help="prior mean of the weights (default: mean for the calibrated "
                            "model, zero for the thesis')")
    robot_cli.add_import_arguments(parser)
    parser.set_defaults(func=run_import)
