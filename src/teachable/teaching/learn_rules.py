"""What the robot may learn from its own execution (Alg. 3, beyond the thesis).

Self-exploration learns every execution as (reached context, executed trajectory), with the
noise of a human demonstration: the thesis' rule, :class:`LearnAlways`. With fixed
hyperparameters the posterior variance then falls wherever the robot went, whatever the path
looked like, so a convoluted self-explored path makes its neighbourhood *certain* (a false
certainty). A :class:`LearnRule` decides per execution, with one method,
``noise_scale(session, gated) -> float | None``:

* None: the execution is not learned (the candidate still counts as visited);
* a number r >= 1: it is learned with observation noise r sigma_s^2 (the skill's per-item noise,
  an exact diagonal change of the factor, O(m^2)): it counts for less than a human item and
  lowers the variance less.

The rules (all small, each one mechanism):

* :class:`LearnClean` — only executions the world reports clean: no contact, no joint-limit
  violation, and ending within ``reach_tolerance`` of the context they were sent to;
* :class:`ExploredNoise` — every self-explored item gets ``scale`` times a human's noise;
* :class:`EvidenceNoise` — uncertainty that reacts to evidence: an execution that ended a
  distance d from where it was sent is learned with noise ``(1 + (d / tolerance)^2)`` sigma_s^2,
  so a region where the robot missed stays uncertain (and a human is asked there);
* :class:`OwnVariance` — an explored item is the model's own guess: its noise is
  sigma_s^2 plus the posterior variance the model gave the prediction it executed;
* :class:`ShapeFilter` — a cost on path shape relative to the neighbouring human data (thesis
  §5): not learned when :func:`shape_cost` exceeds ``max_cost``;
* :class:`AllOf` — several rules at once (not learned if any says so; the scales multiply).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .._validation import check_positive
from .gate import GatedExecution

if TYPE_CHECKING:  # pragma: no cover
    from .session import TeachingSession

__all__ = ["LearnRule", "LearnAlways", "LearnClean", "ExploredNoise", "EvidenceNoise",
           "OwnVariance",
           "ShapeFilter", "AllOf", "shape_cost", "human_items", "reach_error", "LEARN_RULES",
           "make_learn_rule"]


class LearnRule(ABC):
    """Decides whether and how strongly an exploration is learned."""

    #: The rule's name in :data:`LEARN_RULES`.
    name: ClassVar[str]

    @abstractmethod
    def noise_scale(self, session: TeachingSession, gated: GatedExecution) -> float | None:
        """The item's multiplier of sigma_s^2 (>= 1), or None: do not learn it.

        Parameters
        ----------
        session : TeachingSession
            Before the item is added (read only).
        gated : GatedExecution
            The exploration: ``gated.context`` where it was sent, ``gated.execution`` what the
            world reported (``reached``, ``info``).
        """

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items())
        return f"{type(self).__name__}({fields})"


class LearnAlways(LearnRule):
    """The thesis (Alg. 3): every execution is learned as a human demonstration would be."""

    name = "always"

    def noise_scale(self, session, gated) -> float:
        return 1.0


def reach_error(gated: GatedExecution) -> float:
    """Distance from where the execution ended to where it was sent."""
    return float(np.linalg.norm(np.asarray(gated.execution.reached) - gated.context))


class LearnClean(LearnRule):
    """Learn only what the world reports clean: no contact (``info["collision"]``), no
    joint-limit violation (``info["joint_limit_violations"]``) and an end within
    ``reach_tolerance`` of the context it was sent to.

    Parameters
    ----------
    reach_tolerance : float
        In the context's units (the acceptance test's end tolerance is the natural choice).
    """

    name = "clean"

    def __init__(self, reach_tolerance: float) -> None:
        self.reach_tolerance = check_positive(reach_tolerance, "reach_tolerance")

    def noise_scale(self, session, gated) -> float | None:
        info = gated.execution.info
        if info.get("collision") or info.get("joint_limit_violations"):
            return None
        return 1.0 if reach_error(gated) <= self.reach_tolerance else None


class ExploredNoise(LearnRule):
    """Every self-explored item with ``scale`` times a human demonstration's noise.

    Parameters
    ----------
    scale : float
        >= 1.
    """

    name = "explored-noise"

    def __init__(self, scale: float) -> None:
        self.scale = _check_scale(scale)

    def noise_scale(self, session, gated) -> float:
        return self.scale


class EvidenceNoise(LearnRule):
    """Uncertainty that reacts to evidence: noise ``(1 + (d / tolerance)^2)`` sigma_s^2 for an
    execution that ended a distance d from where it was sent.

    A prediction that missed its context by d was wrong by at least d at its end, although the
    model was certain; learning it as if it were exact would certify its neighbours. With this
    noise an execution on target counts as a human item, one that missed by the tolerance
    counts half, one that missed by three tolerances a tenth.

    Parameters
    ----------
    tolerance : float
        The miss (context units) that doubles the noise.
    """

    name = "evidence"

    def __init__(self, tolerance: float) -> None:
        self.tolerance = check_positive(tolerance, "tolerance")

    def noise_scale(self, session, gated) -> float:
        return 1.0 + (reach_error(gated) / self.tolerance) ** 2


class OwnVariance(LearnRule):
    """An explored item is the robot's own guess: learned with noise ``sigma_s^2 + s^2(c)``,
    the posterior weight variance the model itself gave the prediction it executed (a label
    known only up to the model's own error), i.e. ``noise_scale = 1 + s^2(c) / sigma_s^2``."""

    name = "own-variance"

    def noise_scale(self, session, gated) -> float:
        return 1.0 + float(gated.prediction.weight_variance) / float(session.skill.noise_)


def human_items(session: TeachingSession) -> list[int]:
    """Indices of the skill's items that carry a human's path: every item but the session's
    self-explored samples that no human corrected since."""
    skill = session.skill
    if not skill.demonstrations:
        return []
    contexts = skill.contexts
    own = np.zeros(len(contexts), bool)
    for source, flag in (("exploration", True), ("refinement", False)):
        marks = [item.context for item in session.items if item.source == source]
        if marks:       # items at (to round-off) the same context as a mark
            near = np.all(np.isclose(contexts[:, None, :], np.array(marks)[None]), axis=2)
            own = own | near.any(axis=1) if flag else own & ~near.any(axis=1)
    return np.flatnonzero(~own).tolist()


def _detour(path: np.ndarray) -> float:
    """Path length over the straight distance between its ends."""
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    return length / max(float(np.linalg.norm(path[-1] - path[0])), 1e-12)


def _jerk(path: np.ndarray) -> float:
    """Root mean squared third difference per unit of straight distance (scale free)."""
    third = np.diff(path, n=3, axis=0)
    scale = max(float(np.linalg.norm(path[-1] - path[0])), 1e-12)
    return float(np.sqrt(np.mean(np.sum(third**2, axis=1)))) / scale


def shape_cost(session: TeachingSession, context, path, n_neighbours: int = 2) -> float:
    """The cost on path shape of thesis §5, relative to the neighbouring human data: the larger
    of the path's detour (length over straight distance) and its jerk (RMS third difference per
    straight distance), each divided by the mean of the same over the ``n_neighbours`` human
    items (:func:`human_items`) nearest to ``context``, all as encoded in the skill's basis.
    1: shaped like its human neighbours.

    Parameters
    ----------
    session : TeachingSession
    context : array-like, shape (n_context_dims,)
    path : array-like, shape (n_samples, n_dims)
    """
    skill = session.skill
    humans = human_items(session)
    if not humans:
        raise ValueError("shape_cost needs at least one human item in the skill")
    context = np.asarray(context, dtype=float)
    encoder = skill.encoder
    # compared as the skill learns them: encoded in its basis (measurement noise left out)
    path = encoder.decode(encoder.encode(np.asarray(path, dtype=float)))
    demos = [skill.demonstrations[i] for i in humans]
    distance = [float(np.linalg.norm(d.context - context)) for d in demos]
    nearest = [encoder.decode(demos[i].weights) for i in np.argsort(distance)[:n_neighbours]]
    detour = _detour(path) / np.mean([_detour(p) for p in nearest])
    jerk = _jerk(path) / max(float(np.mean([_jerk(p) for p in nearest])), 1e-12)
    return float(max(detour, jerk))


class ShapeFilter(LearnRule):
    """Not learned when the executed path's :func:`shape_cost` exceeds ``max_cost``.

    Parameters
    ----------
    max_cost : float
        > 1 (1.2: 20 % longer or jerkier than the human neighbours).
    """

    name = "shape"

    def __init__(self, max_cost: float) -> None:
        self.max_cost = check_positive(max_cost, "max_cost")

    def noise_scale(self, session, gated) -> float | None:
        execution = gated.execution
        cost = shape_cost(session, execution.reached, execution.trajectory)
        return 1.0 if cost <= self.max_cost else None


class AllOf(LearnRule):
    """Several rules at once: not learned if any rule says so, else the product of scales.

    Parameters
    ----------
    rules : sequence of LearnRule
    """

    name = "all-of"

    def __init__(self, rules: Sequence[LearnRule]) -> None:
        rules = list(rules)
        if not rules or not all(isinstance(r, LearnRule) for r in rules):
            raise ValueError(f"Expected a non-empty sequence of LearnRule, got {rules!r}")
        self.rules = rules

    def noise_scale(self, session, gated) -> float | None:
        scale = 1.0
        for rule in self.rules:
            r = rule.noise_scale(session, gated)
            if r is None:
                return None
            scale *= r
        return scale


def _check_scale(value) -> float:
    value = check_positive(value, "scale")
    if value < 1:
        raise ValueError(f"Expected scale >= 1 (a self-explored item counts at most as a "
                         f"human one), got {value!r}")
    return value


#: The learn rules by name (:func:`make_learn_rule`); ``always`` is the thesis'.
LEARN_RULES: dict[str, type[LearnRule]] = {
    cls.name: cls for cls in (LearnAlways, LearnClean, ExploredNoise, EvidenceNoise,
                              OwnVariance, ShapeFilter)}


def make_learn_rule(spec) -> LearnRule:
    """A learn rule from a config entry: a name (``"always"``), a mapping ``{name: {param:
    value}}`` (e.g. ``{"clean": {"reach_tolerance": 0.02}}``), or a list of those (:class:`AllOf`).
    """
    if isinstance(spec, LearnRule):
        return spec
    if isinstance(spec, str):
        spec = {spec: {}}
    if isinstance(spec, (list, tuple)):
        rules = [make_learn_rule(s) for s in spec]
        return rules[0] if len(rules) == 1 else AllOf(rules)
    if isinstance(spec, dict) and len(spec) == 1:
        (name, params), = spec.items()
        if name not in LEARN_RULES:
            raise ValueError(f"Expected learn rule in {sorted(LEARN_RULES)}, got {name!r}")
        return LEARN_RULES[name](**(params or {}))
    raise ValueError(f"Expected a learn rule name, {{name: params}} or a list of them, got "
                     f"{spec!r}")
