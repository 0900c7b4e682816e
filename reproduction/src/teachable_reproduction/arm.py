"""The robot experiments of thesis §4.2 on a simulated KUKA iiwa (PyBullet, extra ``sim``):
the false certainty of a skill on the arm and ``arm-exploration``.

* False certainty (:func:`judge_certain`, :func:`evaluation_cells`): certain predictions are
  executed through the gate in a second arm with its own random stream and judged by the arm's
  acceptance test; shared with ``arm-refinement``.
* ``arm-exploration`` (§4.2.2, Table 4.7, Fig. 4.11-4.13): self-exploration (Alg. 3) of a 10 x 10
  grid of goals on the table from three demonstrations.

The other two arm experiments have their own modules: ``arm-refinement`` (§4.2.1) in
:mod:`.arm_refinement`, ``arm-joint-space`` (beyond the thesis, its §5) in
:mod:`.arm_joint_space`. The definitions below hold for all three.

Units: metres (contexts are EE target positions, trajectories EE positions), radians (joints).
RMSE (the thesis leaves it undefined): root of the mean over time steps (and contexts) of the
squared Euclidean distance between the predicted mean EE path and the teacher's noise-free path to
that goal. *Goal error*: distance from the end of a path (predicted, or executed and observed by
FK) to the goal. Iteration 1 is the state after the initial demonstrations; each later iteration
follows one more item (a refinement, a self-explored sample or a human demonstration).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import replace

import numpy as np

from teachable.promp import resample
from teachable.skill import Skill
from teachable.teaching import (
    Gate,
    RefineWorst,
    SessionObserver,
    TeachingSession,
    active_request,
    make_learn_rule,
    self_explore,
)
from teachable.teaching.workspace import OutsideWorkspaceError
from teachable.worlds.arm import ArmScene, ArmWorld, path_length

from .acceptance import ARM_ACCEPTANCE
from .arm_figures import write_outputs  # noqa: F401  (the registry finds it here)
from .arm_report import report_exploration  # noqa: F401  (the registry finds it here)
from .arm_setup import (
    FINE_GRID,
    execution_row,
    make_scene,
    make_teacher,
    make_world,
    path_rmse,
    speed_counts,
)
from .arm_summary import summarize  # noqa: F401  (the registry finds it here)
from .common import Refit, judged, make_skill, seed_rng, variant_threshold

#: Offset of the evaluation arm's seed: its observation noise never meets the teaching's.
EVALUATION_STREAM = 1_000_003
#: Offset of the seed of the arm and teacher whose averaged demonstrations are judged
#: (:func:`judge_averaged_teacher`): they meet neither the teaching nor the other floor.
AVERAGED_STREAM = 2_000_003


# ------------------------------------------------------------------------------ false certainty
def unsafe_execution(info: dict) -> bool:
    """Whether an execution's safety report (``Execution.info``) has a contact (pole or table)
    or a joint-limit violation: what the acceptance test calls unsafe and what
    :func:`clean_execution` does not learn from."""
    return bool(info["collision"] or info["joint_limit_violations"])


def judge_certain(skill: Skill, world: ArmWorld, contexts: np.ndarray, reference: np.ndarray,
                  unc_max: float) -> dict:
    """The false certainty of ``skill`` on ``contexts`` : every context with
    ``unc < unc_max`` is executed through the gate (full speed) in ``world`` — a world apart
    from the teaching one, so that the teaching's random streams do not move — and judged by
    :data:`~.acceptance.ARM_ACCEPTANCE` against the teacher's own paths
    ``reference`` (K, n_steps, 3); end point and path from forward kinematics of the measured
    joints. A certain prediction the gate refuses for leaving the workspace counts as failed
    (unsafe)."""
    unc = skill.uncertainty(contexts)
    gate = Gate(unc_max)
    certain = np.flatnonzero(gate.certain(unc, skill=skill))
    if certain.size == 0:
        return {"rate": None, "tested": 0, "failed": 0, "end": 0, "path": 0, "length": 0,
                "unsafe": 0}
    paths, unsafe = [], []
    for k in certain:
        try:
            info = gate.execute_prediction(skill, world, contexts[k]).execution.info
        except OutsideWorkspaceError:       # refused by the gate: certain, and unsafe
            paths.append(skill.predict_mean(contexts[k][None])[0])
            unsafe.append(True)
            continue
        paths.append(info["ee_path"])
        unsafe.append(unsafe_execution(info))
    verdicts = ARM_ACCEPTANCE.judge(np.array(paths), contexts[certain], reference[certain],
                                    unsafe)
    return {**judged(verdicts), "length_ratio": float(np.mean(verdicts.length_ratio))}


def judge_teacher(config: dict, world: ArmWorld, contexts: np.ndarray, seed: int,
                  n_steps: int) -> dict:
    """The floor of the test: the teacher's own demonstrations at ``contexts`` (a teacher with
    its own random stream, recorded on the evaluation arm ``world``) judged by
    :data:`~.acceptance.ARM_ACCEPTANCE` against its own ideal paths, as a certain
    prediction is (its measured EE path on ``n_steps`` equally spaced phases): how often one
    human demonstration is itself what the test calls wrong."""
    teacher = make_teacher(config, world, seed + EVALUATION_STREAM)
    paths, unsafe = [], []
    for g in contexts:
        info = teacher.record_demonstration(g).info
        paths.append(resample(info["ee_path"], n_steps))
        unsafe.append(unsafe_execution(info))
    reference = np.array([teacher.ideal_path(g, n_steps) for g in contexts])
    return judged(ARM_ACCEPTANCE.judge(np.array(paths), contexts, reference, unsafe))


def judge_averaged_teacher(config: dict, world: ArmWorld, contexts: np.ndarray, seed: int,
                           n_steps: int, counts) -> dict[str, dict]:
    """The floor of a model that averages: for each k in ``counts``, the plain average of k of
    the teacher's demonstrations of each context (recorded on ``world`` by a teacher with its
    own random stream), executed on ``world`` at full speed and judged by
    :data:`~.acceptance.ARM_ACCEPTANCE` as a certain prediction is. The average
    is the teacher's own path, not a model's prediction, so it does not pass the gate (like the
    teacher's recordings and its noise-free reference).

    The project's models are linear smoothers of the human demonstrations: the ProMP's ridge
    regression and the GP's mean are linear in them, and an explored item is the model's own
    mean executed. Their prediction at a context is a weighted average of the human paths
    (weights summing to one with the data-mean prior; the zero prior shrinks it as well),
    whose share of the teacher's independent imperfections is smallest when k demonstrations
    of that very context have equal weights. So no strategy with k human items
    can be expected to fail the test less often than this, at any context: the bar a target on
    human effort and false certainty must clear to be reachable. Returns ``{str(k): judged}``.
    """
    counts = sorted({int(k) for k in counts})
    teacher = make_teacher(config, world, seed + AVERAGED_STREAM)
    paths = {k: [] for k in counts}
    unsafe = {k: [] for k in counts}
    for g in contexts:
        shown = [resample(teacher.record_demonstration(g).info["ee_path"], n_steps)
                 for _ in range(counts[-1])]
        for k in counts:
            info = world.execute(np.mean(shown[:k], axis=0)).info
            paths[k].append(resample(info["ee_path"], n_steps))
            unsafe[k].append(unsafe_execution(info))
    reference = np.array([teacher.ideal_path(g, n_steps) for g in contexts])
    return {str(k): judged(ARM_ACCEPTANCE.judge(np.array(paths[k]), contexts, reference,
                                                unsafe[k])) for k in counts}


def evaluation_cells(grid_size: int, per_side: int) -> np.ndarray:
    """Indices of an evenly spaced ``per_side`` x ``per_side`` sub-grid (corners included) of
    a row-major ``grid_size`` x ``grid_size`` grid."""
    picks = np.unique(np.round(np.linspace(0, grid_size - 1, per_side)).astype(int))
    return np.array([r * grid_size + c for r in picks for c in picks])


class _CertaintyWatch(SessionObserver):
    """False certainty (:func:`judge_certain`) on the evaluation cells at iteration 1 and every
    ``every`` iterations; the loop's driver adds the final state."""

    def __init__(self, world: ArmWorld, cells: np.ndarray, reference: np.ndarray,
                 every: int, first: dict | None = None) -> None:
        self.world, self.cells, self.reference, self.every = world, cells, reference, every
        self.first = first          # iteration 1 is shared by every strategy of a seed
        self.points: list[dict] = []

    def judge(self, session, iteration: int) -> None:
        if self.points and self.points[-1]["iteration"] == iteration:
            return
        result = judge_certain(session.skill, self.world, session.candidates[self.cells],
                               self.reference[self.cells], session.unc_max)
        self.points.append({"iteration": iteration, **result,
                            "human_items": session.human_demonstrations + session.refinements})

    def on_state(self, session, record) -> None:
        if record.iteration == 1 and self.first is not None:
            self.points.append(dict(self.first))
        elif record.iteration == 1 or record.iteration % self.every == 0:
            self.judge(session, record.iteration)


# ------------------------------------------------------------------------------ exploration
def clean_execution(execution) -> bool:
    """Learn only from executions that touched neither the pole nor the table and asked for no
    joint beyond its limits (beyond the thesis: the safety report decides what the robot may
    learn from itself); used as ``self_explore(..., learn=clean_execution)``."""
    return not unsafe_execution(execution.info)


class _GridWatch(SessionObserver):
    """What ``arm-exploration`` measures at every state over the grid (certain fraction and
    fine-grid area, path RMSE, goal error, length ratio; uncertainty maps when ``snap``) and
    one row per execution (with the uncertainty the gate saw)."""

    def __init__(self, grid: np.ndarray, fine: np.ndarray, reference: np.ndarray,
                 unc_max: float, snap: bool) -> None:
        self.grid, self.fine, self.reference, self.unc_max = grid, fine, reference, unc_max
        self.reference_length = np.array([path_length(r) for r in reference])
        self.snap = snap
        self.maps: list[dict] = []
        self.cells: dict = {}
        self.rows: list[dict] = []

    def on_state(self, session, record) -> dict:
        s, grid, unc_max = session.skill, self.grid, self.unc_max
        means = s.predict_mean(grid)
        unc = s.uncertainty(grid)
        gate = Gate(unc_max)
        certain = gate.certain(unc, skill=s)
        rmse = path_rmse(means, self.reference)
        goal_error = np.linalg.norm(means[:, -1] - grid, axis=1)
        length_ratio = np.array([path_length(m) for m in means]) / self.reference_length
        if self.snap:
            self.maps.append({"uncertainty": unc, "contexts": s.contexts.copy()})
        cells = {"rmse": rmse, "goal_error": goal_error, "uncertainty": unc}
        self.cells.setdefault("first", cells)
        self.cells["last"] = cells
        squared = _mean_over(rmse**2, certain)
        return {"certain_fraction": float(np.mean(certain)),
                "certain_area_fine": float(np.mean(gate.certain(s.uncertainty(self.fine),
                                                                skill=s))),
                "rmse": float(np.sqrt(np.mean(rmse**2))),
                "rmse_certain": None if squared is None else float(np.sqrt(squared)),
                "goal_error": float(np.mean(goal_error)),
                "goal_error_certain": _mean_over(goal_error, certain),
                "length_ratio_certain": _mean_over(length_ratio, certain),
                "refinements": session.refinements,
                "refused": session.refused_explorations}

    def on_execution(self, session, gated) -> None:
        # before the sample is learned: the uncertainty the gate saw
        row = execution_row(gated.execution, gated.context, gated.uncertainty, self.unc_max)
        row["cell"] = int(gated.candidate)
        self.rows.append(row)


def _mean_over(values: np.ndarray, mask: np.ndarray) -> float | None:
    return float(np.mean(values[mask])) if mask.any() else None


def _growth(series: dict) -> dict:
    """Whether and how steadily the certain area (grid cells and fine grid) grew."""
    certain = np.asarray(series["certain_fraction"])
    fine_area = np.asarray(series["certain_area_fine"])
    return {"area_never_fell": bool(np.all(np.diff(certain) >= -1e-12)),
            "area_grew_every_iteration": bool(np.all(np.diff(certain) > 0)),
            "growth_fraction": float(np.mean(np.diff(certain) > 0)) if len(certain) > 1
            else 0.0,
            "grew_first_5": bool(np.all(np.diff(certain[:6]) > 0)),
            "fine_area_never_fell": bool(np.all(np.diff(fine_area) >= -1e-12)),
            "fine_growth_fraction": (float(np.mean(np.diff(fine_area) > 0))
                                     if len(fine_area) > 1 else 0.0),
            # iterations from the start during which the area grew every time
            "fine_growth_streak": int(np.argmin(np.append(np.diff(fine_area) > 0, False)))}


def run_exploration(config: dict, seed: int, settings: dict | None = None,
                    max_iterations: int | None = None, snapshot: bool | None = None,
                    clean: bool = False, rule: str = "max-uncertainty-below-trigger", *,
                    learn=None, refine_worst: dict | None = None, request: bool = False,
                    certainty: bool = False, first_certainty: dict | None = None,
                    gate=None, averaged: float | None = None,
                    refit: bool | str = False) -> dict:
    """One seed of ``arm-exploration``: Alg. 3 on an n x n grid of table goals (``clean``:
    learn only from executions without contacts or limit violations, :func:`clean_execution`;
    ``learn``: a learn rule spec, ``refine_worst``: a :class:`~teachable.teaching.RefineWorst`
    spec; ``request``: active request alone instead of Alg. 3; ``certainty``: measure the
    false certainty on the config's evaluation cells in a second world;
    ``first_certainty``: the seed's iteration-1 judgement, the same for every strategy of the
    config's skill and gate; ``gate``: ``"acceptance"`` for unc_max calibrated to the arm's
    acceptance test on the initial skill, a number, or None for the config's; ``averaged``:
    with ``"acceptance"``, also ask for that many demonstrations' worth of averaging
    (:func:`~teachable.teaching.averaging_threshold`, the smaller threshold); ``refit``:
    ``True`` or ``"kernel"`` for hyperparameters fitted after the initial demonstrations and
    after every item, with or without sigma_s^2,
    :meth:`~teachable_reproduction.common.Refit.from_spec`)."""
    settings = settings or config["skill"]
    refitter = Refit.from_spec(refit)
    if refitter is not None:
        settings = {**settings, "fit_hyperparameters": True}
    snap = seed == config["snapshot_seed"] if snapshot is None else snapshot
    scene = make_scene(config, seed)
    grid = scene.grid(config["grid_size"])
    # the grid cells are the goal marks of this scene (pictures only)
    scene = replace(scene, goals=tuple(tuple(g[:2]) for g in grid), n_highlighted=0)
    initial = scene.random_contexts(config["n_initial"], seed_rng(seed, 0))
    started = time.perf_counter()
    evaluate = config.get("evaluate", {})
    with make_world(config, scene, seed) as world, \
            _evaluation_world(config, scene, seed, certainty) as judge_world:
        teacher = make_teacher(config, world, seed)
        reference = np.array([teacher.ideal_path(g, settings["n_steps"]) for g in grid])
        skill = make_skill(settings)
        for g in initial:
            skill.add_demonstration(g, teacher.demonstrate(g))
        if refitter is not None:
            refitter.fit(skill)
        unc_max = (variant_threshold({"gate": gate, "averaged": averaged}, skill, ARM_ACCEPTANCE)
                   or config["unc_max"])
        # the certain *area*: the fraction of the grid region (sampled on a fine 40 x 40 grid)
        # where unc < unc_max; the 10 x 10 cells only change in steps of 1 %
        watch = _GridWatch(grid, scene.grid(FINE_GRID), reference, unc_max, snap)
        observers: list[SessionObserver] = [watch] if refitter is None else [refitter, watch]
        if certainty:
            cells = evaluation_cells(config["grid_size"], evaluate.get("cells_per_side", 4))
            observers.append(_CertaintyWatch(judge_world, cells, reference,
                                             evaluate.get("every", 30), first_certainty))
        session = TeachingSession(skill, grid, unc_max=unc_max, world=world, rule=rule,
                                  stopping=config["stopping"], random_state=seed_rng(seed, 2),
                                  observers=observers)
        n_iterations = max_iterations or config["max_iterations"]
        if request:
            records = active_request(session, teacher, max_iterations=n_iterations)
        else:
            rule_spec = make_learn_rule(learn) if learn is not None else None
            records = self_explore(session, teacher, max_iterations=n_iterations,
                                   learn=clean_execution if clean else rule_spec,
                                   refine=None if refine_worst is None
                                   else RefineWorst(**refine_worst))
        if certainty:
            observers[-1].judge(session, len(records))
        image = None
        if snap:
            image = world.render(640, 480, points=skill.contexts,
                                 camera={"yaw": 75.0, "pitch": -45.0, "distance": 1.45})
    series = {key: [r.metrics[key] for r in records] for key in records[0].metrics}
    series.update(human_demonstrations=[r.human_demonstrations for r in records],
                  explorations=[r.explorations for r in records],
                  actions=[r.action for r in records],
                  mean_uncertainty=[float(np.mean(r.uncertainties)) for r in records])
    out = {"seed": seed, "series": series, "executions": watch.rows,
           "speed": speed_counts(watch.rows), "cells": watch.cells, "initial": initial,
           "seconds": time.perf_counter() - started, "unc_max": unc_max, **_growth(series)}
    if certainty:
        out["certainty"] = observers[-1].points
        out["learned_unsafe"] = _learned_unsafe(session, watch.rows)
    if refitter is not None:
        out["refit"] = refitter.digest(skill)
    if snap:
        out.update(maps=watch.maps, grid=grid, image=image,
                   final_means=skill.predict_mean(grid), reference=reference)
    return out


def _learned_unsafe(session: TeachingSession, rows: list[dict]) -> int:
    """Explorations learned although the world reported a contact or a limit violation (and
    not replaced by a human's correction since)."""
    corrected = [item.context for item in session.items if item.source == "refinement"]
    learned = {item.candidate for item in session.items if item.source == "exploration"
               and not any(np.allclose(item.context, c) for c in corrected)}
    return sum(1 for r in rows if r["cell"] in learned
               and (r["pole_contact"] or r["table_contact"] or r["joint_limit_violations"]))


@contextlib.contextmanager
def _evaluation_world(config: dict, scene: ArmScene, seed: int, needed: bool):
    """A second arm for the false-certainty executions (its own random stream), or None."""
    if not needed:
        yield None
        return
    with make_world(config, scene, seed + EVALUATION_STREAM) as world:
        yield world


def run_exploration_seed(config: dict, seed: int) -> dict:
    """``arm-exploration`` for one seed, with the length-scale sweep (shorter runs), and the
    strategies compared (active request alone, the variants of self-exploration), each with
    its false certainty."""
    out = run_exploration(config, seed, certainty=True)
    scene = make_scene(config, seed)
    cells = evaluation_cells(config["grid_size"], config.get("evaluate", {}).get(
        "cells_per_side", 4))
    with make_world(config, scene, seed + EVALUATION_STREAM) as world:
        out["teacher_floor"] = judge_teacher(config, world, scene.grid(config["grid_size"])[cells],
                                             seed, config["skill"]["n_steps"])
    counts = config.get("evaluate", {}).get("averaged_floor")
    if counts:
        with make_world(config, scene, seed + AVERAGED_STREAM) as world:
            out["averaged_floor"] = judge_averaged_teacher(
                config, world, scene.grid(config["grid_size"])[cells], seed,
                config["skill"]["n_steps"], counts)
    out["strategies"] = {}
    first = out["certainty"][0]
    if config.get("compare_active_request"):
        out["strategies"]["active-request"] = _strategy_digest(run_exploration(
            config, seed, snapshot=False, request=True, certainty=True,
            first_certainty=first))
    for name, spec in (config.get("variants") or {}).items():
        if spec is None:                # switched off (the quick form leaves some out)
            continue
        own_model = any(k in spec for k in ("skill", "gate", "refit"))   # its own iteration 1
        request = spec.get("request", False)
        digest = _strategy_digest(run_exploration(
            config, seed, {**config["skill"], **spec.get("skill", {})}, snapshot=False,
            certainty=True, learn=spec.get("learn"), refine_worst=spec.get("refine"),
            request=request, first_certainty=None if own_model else first,
            gate=spec.get("gate"), averaged=spec.get("averaged"),
            refit=spec.get("refit", False)))
        out["strategies"][name if request else f"self-exploration, {name}"] = digest
    sweep = config.get("sensitivity", {})
    out["sensitivity"] = {}
    thesis_rule = "max-uncertainty-below-trigger"
    variants = ([(f"l={v:g}", {"length_scale": v}, False, thesis_rule)
                 for v in sweep.get("length_scale", [])]
                + [(f"sigma_s^2={v:g}", {"noise": v}, False, thesis_rule)
                   for v in sweep.get("noise", [])]
                + ([("learn only clean executions", {}, True, thesis_rule)]
                   if sweep.get("clean") else [])
                + [(f"exploration rule {r}", {}, False, r) for r in sweep.get("rules", [])])
    for key, change, clean, rule in variants:
        full_length = clean or rule != thesis_rule     # compared with the main run
        result = run_exploration(config, seed, {**config["skill"], **change},
                                 max_iterations=(config["max_iterations"] if full_length
                                                 else sweep.get("max_iterations")),
                                 snapshot=False, clean=clean, rule=rule)
        s = result["series"]
        out["sensitivity"][key] = {
            "initial_area": s["certain_fraction"][0], "final_area": s["certain_fraction"][-1],
            "iterations": len(s["certain_fraction"]),
            "humans": s["human_demonstrations"][-1] - config["n_initial"],
            "goal_error_certain": s["goal_error_certain"][-1],
            "rmse": s["rmse"][-1], "length_ratio_certain": s["length_ratio_certain"][-1],
            "table_contacts": result["speed"]["table_contacts"],
            "joint_limit_violations": result["speed"]["joint_limit_violations"],
            "explorations": s["explorations"][-1],
            "growth_fraction": result["growth_fraction"],
            "fine_growth_fraction": result["fine_growth_fraction"]}
    return out


def _strategy_digest(result: dict) -> dict:
    """What the trade-off figure needs of one strategy's run."""
    s = result["series"]
    return {"series": {k: s[k] for k in ("certain_fraction", "rmse", "rmse_certain",
                                         "length_ratio_certain", "goal_error_certain",
                                         "human_demonstrations", "refinements",
                                         "explorations", "refused")},
            "certainty": result["certainty"], "learned_unsafe": result["learned_unsafe"],
            "speed": result["speed"], "unc_max": result["unc_max"],
            **({"refit": result["refit"]} if "refit" in result else {})}
