"""The teaching session: the one owner of a teaching loop's state (thesis ch. 3).

A :class:`TeachingSession` holds a skill, its candidate contexts C with their live uncertainty
(the :class:`~teachable.gp.candidates.CandidateSet` it owns), which candidates were acted on,
the per-iteration records and the items it added. Its methods are the steps of the thesis'
algorithms, each usable on its own (a browser, an operator console, a script):

* :meth:`~TeachingSession.next_request` — Alg. 2: the candidate a human should demonstrate;
  :meth:`~TeachingSession.demonstrate` records the answer (both in one:
  :meth:`~TeachingSession.request_demonstration`);
* :meth:`~TeachingSession.next_exploration` / :meth:`~TeachingSession.explore` — Alg. 3: the
  certain candidate to execute, and its execution learned as (reached context, trajectory);
* :meth:`~TeachingSession.execute_prediction` — Alg. 1: a prediction through the session's
  :class:`~teachable.teaching.gate.Gate`, the only road to the world;
* :meth:`~TeachingSession.correct` — Alg. 4: a correction replaces its context's data;
* :meth:`~TeachingSession.undo` — takes the latest item back;
* :meth:`~TeachingSession.record_state` — one iteration's record (observers add metrics);
  :meth:`~TeachingSession.iterate` — the loop skeleton over any step.

The loops :func:`~teachable.teaching.active_request`, :func:`~teachable.teaching.self_explore`
and :func:`~teachable.teaching.refine` are thin drivers over these steps.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from .._validation import check_context, check_int, check_random_state
from ..gp.candidates import CandidateSet
from ..skill import Skill
from .candidate_pool import CandidatePool
from .choosers import CandidateChooser
from .exploration import ExplorationRule, make_exploration_rule
from .gate import Gate, GatedExecution, Stopping, gate_of
from .learn_rules import LearnRule
from .observers import SessionObserver
from .protocols import Execution, Teacher, World, trajectory_and_times
from .recorders import Recorder, SkillRecorder
from .records import IterationRecord, SessionItem
from .requests import RequestStrategy, make_request_strategy
from .workspace import OutsideWorkspaceError

__all__ = ["TeachingSession"]


class TeachingSession:
    """A skill being taught over fixed candidate contexts, one step at a time.

    Parameters
    ----------
    skill : Skill
        Usually holding a few initial demonstrations; modified in place (through ``recorder``).
    candidates : array-like, shape (K, n_context_dims), optional
        The set C of contexts to master (needed by requests and exploration, not by
        :meth:`execute_prediction` or :meth:`correct`).
    unc_max : float, optional
        The uncertainty trigger of the gate, of exploration and of stopping (builds
        ``Gate(unc_max, slow_speed, stopping)``; give either this or ``gate``).
    world : World, optional
        Where predictions are executed (needed by :meth:`execute_prediction` and :meth:`explore`).
    strategy : str or RequestStrategy
        Default request strategy (a name in :data:`~teachable.teaching.REQUEST_STRATEGIES`).
    rule : str or ExplorationRule
        Default exploration rule (a name in :data:`~teachable.teaching.EXPLORATION_RULES`).
    stopping : {"all", "mean"}, default "all"
        When the candidates count as mastered (:attr:`~teachable.teaching.gate.Verdict.mastered`).
    slow_speed : float, default 0.25
        Speed (fraction of full, in (0, 1)) of uncertain and refined executions.
    gate : Gate, optional
        The gate itself (instead of ``unc_max``, ``slow_speed`` and ``stopping``); the world's
        ``bounds`` are checked besides its own.
    random_state : int or Generator, optional
        The stream of randomised choosers.
    observers : iterable of SessionObserver
    human_demonstrations : int, optional
        Human demonstrations already in the skill (default: ``skill.n_demonstrations``).
    visited : array-like of bool, shape (K,), optional
        Candidates that already have data (default: none).
    recorder : Recorder, optional
        Where items go (default: :class:`~teachable.teaching.recorders.SkillRecorder`, the skill
        itself); its ``skill`` must be ``skill``.
    """

    def __init__(self, skill: Skill, candidates=None, *, unc_max: float | None = None,
                 world: World | None = None,
                 strategy: str | RequestStrategy = "max-uncertainty",
                 rule: str | ExplorationRule = "max-uncertainty-below-trigger",
                 stopping: Stopping | None = None, slow_speed: float | None = None,
                 random_state: int | np.random.Generator | None = None,
                 observers: Iterable[SessionObserver] = (),
                 human_demonstrations: int | None = None, visited=None,
                 recorder: Recorder | None = None, gate: Gate | None = None) -> None:
        if not isinstance(skill, Skill):
            raise ValueError(f"Expected skill to be a Skill, got {type(skill).__name__}")
        self._skill = skill
        self._gate = gate_of(gate, unc_max, slow_speed, stopping)
        self.world = world
        self.strategy = _chooser(strategy, make_request_strategy, RequestStrategy, "strategy")
        self.rule = _chooser(rule, make_exploration_rule, ExplorationRule, "rule")
        self._rng = check_random_state(random_state)
        self._recorder = recorder if recorder is not None else SkillRecorder(skill)
        if self._recorder.skill is not skill:
            raise ValueError("Expected a recorder that writes into this session's skill, got "
                             "one that writes elsewhere")
        self._observers: list[SessionObserver] = []
        for observer in observers:
            self.add_observer(observer)
        self._pool = CandidatePool(skill, candidates, visited)
        self._records: list[IterationRecord] = []
        self._items: list[SessionItem] = []
        self.human_demonstrations = (skill.n_demonstrations if human_demonstrations is None
                                     else check_int(human_demonstrations,
                                                    "human_demonstrations", 0))
        self.explorations = 0
        self.refinements = 0
        #: Explorations refused for leaving the workspace: by the gate (the prediction, nothing
        #: executed) or by the session (the executed path, not learned).
        self.refused_explorations = 0

    # ------------------------------------------------------------------ state (SessionView)
    @property
    def skill(self) -> Skill:
        """The skill being taught."""
        return self._skill

    @property
    def candidates(self) -> np.ndarray:
        """The candidate contexts, shape (K, n_context_dims) (read-only)."""
        return self._pool.contexts

    @property
    def candidate_set(self) -> CandidateSet:
        """The session's candidate set of :attr:`candidates`, in step with the skill."""
        return self._pool.candidate_set

    @property
    def uncertainties(self) -> np.ndarray:
        """``unc`` of every candidate now, shape (K,)."""
        return self.candidate_set.uncertainty()

    @property
    def gate(self) -> Gate:
        """The session's gate: what is certain, and how predictions are executed."""
        return self._gate

    @property
    def unc_max(self) -> float:
        """The gate's trigger."""
        return self._gate.unc_max

    @property
    def stopping(self) -> Stopping:
        """The gate's stopping rule."""
        return self._gate.stopping

    @property
    def certain(self) -> np.ndarray:
        """The candidates the gate would run at full speed now, shape (K,) of bool:
        ``unc < unc_max``, and none while the skill's fit is not trusted
        (:attr:`Skill.untrusted_fit_`); the workspace is checked when one is executed."""
        return self._gate.certain(self.uncertainties, skill=self._skill)

    @property
    def slow_speed(self) -> float:
        """The gate's speed of uncertain and refined executions."""
        return self._gate.slow_speed

    @property
    def rng(self) -> np.random.Generator:
        return self._rng

    @property
    def visited(self) -> np.ndarray:
        """Candidates demonstrated or explored, shape (K,) (a copy); an exploration the
        ``learn`` filter rejected counts as visited too."""
        return self._pool.visited

    @visited.setter
    def visited(self, visited) -> None:
        """Say which candidates have data, shape (K,) of bool: for a caller that learns of
        items recorded elsewhere (e.g. another process writing the store this session records
        into)."""
        self._pool.visited = visited

    @property
    def available(self) -> np.ndarray:
        """Candidates not visited yet, shape (K,)."""
        return self._pool.available

    @property
    def records(self) -> tuple[IterationRecord, ...]:
        """The states recorded so far (:meth:`record_state`)."""
        return tuple(self._records)

    @property
    def items(self) -> tuple[SessionItem, ...]:
        """The items this session added and did not undo, oldest first."""
        return tuple(self._items)

    @property
    def observers(self) -> tuple[SessionObserver, ...]:
        return tuple(self._observers)

    def add_observer(self, observer: SessionObserver) -> None:
        """Call ``observer``'s hooks from now on (after the observers added before)."""
        if not isinstance(observer, SessionObserver):
            raise ValueError(f"Expected a SessionObserver, got {type(observer).__name__}")
        self._observers.append(observer)

    def is_certain(self, uncertainties: np.ndarray | None = None) -> bool:
        """Whether the candidates count as mastered: the gate's stopping rule (thesis
        §3.2.2; never while the skill's fit is not trusted, :attr:`Skill.untrusted_fit_`)."""
        unc = self.uncertainties if uncertainties is None else uncertainties
        return self._gate.judge(unc, skill=self._skill).mastered

    def is_done(self, uncertainties: np.ndarray | None = None) -> bool:
        """Certain, or no candidate left to act on: a loop stops here."""
        return self.is_certain(uncertainties) or not self.available.any()

    def record_state(self) -> IterationRecord:
        """Record the current state as the next iteration (observers add ``metrics``); the
        next step marks it with what followed it."""
        uncertainties = self.uncertainties
        record = IterationRecord(len(self._records) + 1, uncertainties,
                                 self.human_demonstrations, self.explorations,
                                 trusted=self._gate.trusts(self._skill))
        for observer in self._observers:
            metrics = observer.on_state(self, record)
            if metrics:
                record.metrics.update(metrics)
        self._records.append(record)
        return record

    def predicted_means(self) -> np.ndarray:
        """Mean trajectories of every candidate from the candidate set in the skill's space,
        shape (K, n_steps, n_columns), each equal to ``skill.predict(c).mean`` to round-off (a
        pose skill's decoded from its tangent coordinates, so that a workspace box of poses
        checks them)."""
        skill = self._skill
        n_dims = skill.n_dims or 1
        paths = skill.mean_paths(self.candidates, self.candidate_set.mean(skill.n_basis * n_dims))
        return skill.tangent_to_poses(paths, self.candidates)

    # ------------------------------------------------------------------ Alg. 2: request
    def next_request(self, strategy: RequestStrategy | str | None = None) -> int | None:
        """Alg. 2: the candidate to ask a demonstration for (None: certain, or no candidate
        left without data)."""
        chooser = self.strategy if strategy is None else _chooser(
            strategy, make_request_strategy, RequestStrategy, "strategy")
        if self.is_done():
            return None
        return chooser.choose(self, self.available)

    def demonstrate(self, target, trajectory, times=None) -> SessionItem:
        """Record a human demonstration.

        Parameters
        ----------
        target : int or array-like, shape (n_context_dims,)
            A candidate index (the answer to a request) or any context; a context equal to a
            candidate counts as that candidate.
        trajectory : array-like, shape (n_samples, n_dims), or TimedDemonstration
            A teacher's answer as it came (a TimedDemonstration brings its time stamps).
        times : array-like, shape (n_samples,), optional
            Seconds, kept with the item (the duration it teaches).

        Returns
        -------
        SessionItem
            For a candidate the factor row was read from the candidate set (O(m)).
        """
        trajectory, times = trajectory_and_times(trajectory, times)
        if isinstance(target, (int, np.integer)) and not isinstance(target, bool):
            j: int | None = self._pool.index(target)
            context = self._pool.contexts[j]
        else:
            context = check_context(target, self._skill.n_context_dims)
            j = self._pool.index_of(context)
        self._check_inside(trajectory, "the demonstration")
        item_id = self._recorder.add(context, trajectory, "human", times,
                                     candidates=self._pool.set_or_none())
        self.human_demonstrations += 1
        if j is not None:
            self._pool.mark(j)
            self._mark("request", j)
        return self._added(SessionItem("human", context, trajectory, item_id, candidate=j,
                                       times=_kept(times)))

    def request_demonstration(self, teacher: Teacher) -> SessionItem | None:
        """Alg. 2, one step: ask ``teacher`` to demonstrate :meth:`next_request`'s candidate
        and record it (None: nothing to ask for)."""
        j = self.next_request()
        if j is None:
            return None
        return self.demonstrate(j, teacher.demonstrate(self._pool.contexts[j]))

    def iterate(self, step: Callable[[TeachingSession], object],
                max_iterations: int) -> list[IterationRecord]:
        """The loop skeleton of Alg. 2 and 3: record the state; stop when :meth:`is_done` or
        after ``max_iterations`` states; otherwise ``step(self)``; repeat.

        Returns
        -------
        records : list of IterationRecord
            The states recorded by this call (the last one's action is "stop").
        """
        max_iterations = check_int(max_iterations, "max_iterations", 1)
        records = []
        for iteration in range(1, max_iterations + 1):
            record = self.record_state()
            records.append(record)
            if self.is_done(record.uncertainties) or iteration == max_iterations:
                break
            step(self)
        return records

    # ------------------------------------------------------------------ Alg. 1: the gate
    def execute_prediction(self, context, *, slow: bool = False, require_certain: bool = False,
                           candidate: int | None = None) -> GatedExecution:
        """Execute the prediction for ``context`` in the session's world through its gate
        (:meth:`Gate.execute_prediction`, Alg. 1): full speed only if certain (and not
        ``slow``), else ``slow_speed``; with ``require_certain`` an uncertain prediction raises
        :class:`~teachable.teaching.UncertainExecutionError` instead. Observers see it."""
        if self.world is None:
            raise ValueError("this session has no world: pass world= to execute predictions")
        gated = self._gate.execute_prediction(self._skill, self.world, context, slow=slow,
                                   require_certain=require_certain, candidate=candidate)
        for observer in self._observers:
            observer.on_execution(self, gated)
        return gated

    # ------------------------------------------------------------------ Alg. 3: exploration
    def next_exploration(self, rule: ExplorationRule | str | None = None) -> int | None:
        """Alg. 3: the available candidate to execute on its own (None: none is below the
        trigger, none is left, or the skill's fit is not trusted)."""
        chooser = self.rule if rule is None else _chooser(
            rule, make_exploration_rule, ExplorationRule, "rule")
        available = self.available
        if not available.any() or not self._gate.trusts(self._skill):  # nothing is certain
            return None
        return chooser.choose(self, available)

    def explore(self, candidate: int, learn=None) -> tuple[GatedExecution, SessionItem | None]:
        """Alg. 3: execute candidate ``candidate`` through the gate (it must be certain) and
        learn (reached context, executed trajectory), unless ``learn`` says no.

        Parameters
        ----------
        candidate : int
        learn : LearnRule or callable, optional
            A :class:`~teachable.teaching.learn_rules.LearnRule` (its ``noise_scale(session,
            gated)`` gives the item's multiplier of sigma_s^2, or None: not learned), or
            ``learn(execution) -> bool`` (True: learned as a human demonstration would be).
            Default: always learned, as in the thesis.

        Returns
        -------
        gated : GatedExecution
        item : SessionItem or None
            The exploration item (None when ``learn`` rejected the execution).

        Raises
        ------
        OutsideWorkspaceError
            When the gate refuses the prediction for leaving the world's workspace (nothing is
            executed), or the executed path left it (nothing is learned); the candidate counts
            as visited, ``refused_explorations`` as one more.
        """
        j = self._pool.index(candidate)
        try:
            gated = self.execute_prediction(self._pool.contexts[j], require_certain=True,
                                            candidate=j)
        except OutsideWorkspaceError:
            # refused by the gate (nothing executed): the candidate is done with, as in Alg. 3
            # after an execution, and the caller decides what follows
            self._pool.mark(j)
            self._mark("explore", j)
            self.refused_explorations += 1
            raise
        self._pool.mark(j)
        self._mark("explore", j)
        execution: Execution = gated.execution
        if isinstance(learn, LearnRule):
            noise_scale = learn.noise_scale(self, gated)
        else:
            noise_scale = 1.0 if learn is None or learn(execution) else None
        if noise_scale is None:
            return gated, None
        try:
            self._check_inside(execution.trajectory, "the executed path")
        except OutsideWorkspaceError:
            self.refused_explorations += 1
            raise
        item_id = self._recorder.add(execution.reached, execution.trajectory, "exploration",
                                     noise_scale=noise_scale)
        self.explorations += 1
        return gated, self._added(SessionItem("exploration", execution.reached,
                                              execution.trajectory, item_id, candidate=j))

    # ------------------------------------------------------------------ Alg. 4: refinement
    def correct(self, context, trajectory, times=None) -> SessionItem:
        """Alg. 4: a corrected trajectory for ``context`` replaces that context's
        demonstration, or is added when the context has none; a human's correction counts as
        a human item (``noise_scale`` 1, also when it replaces a self-explored sample).
        ``trajectory`` may be a teacher's TimedDemonstration (its times are kept, as
        ``times`` are)."""
        trajectory, times = trajectory_and_times(trajectory, times)
        context = check_context(context, self._skill.n_context_dims)
        self._check_inside(trajectory, "the correction")
        index = self._skill.find_demonstration(context)
        if index is None:
            item_id = self._recorder.add(context, trajectory, "refinement", times)
        else:
            scale = None if self._skill.demonstrations[index].noise_scale == 1.0 else 1.0
            item_id = self._recorder.replace(index, trajectory, context, times,
                                             noise_scale=scale)
        self.refinements += 1
        candidate = self._pool.index_of(context)
        self._mark("refine", candidate)
        return self._added(SessionItem("refinement", context, trajectory, item_id,
                                       candidate=candidate, replaced=index,
                                       times=_kept(times)))

    def fit_hyperparameters(self, **kwargs) -> None:
        """Fit the skill's hyperparameters (:meth:`Skill.fit_hyperparameters` with ``kwargs``)
        through the recorder: over a store the fit is recorded in its log (a reopened store
        rebuilds the fitted skill)."""
        self._recorder.fit_hyperparameters(**kwargs)

    # ------------------------------------------------------------------ undo
    def undo(self) -> SessionItem | None:
        """Take back the latest item this session added (None: there is none): the skill, the
        counts and the visited candidates are as before it (the records stay)."""
        if not self._items:
            return None
        item = self._items[-1]
        self._recorder.undo()
        self._items.pop()
        if item.source == "human":
            self.human_demonstrations -= 1
        elif item.source == "exploration":
            self.explorations -= 1
        else:
            self.refinements -= 1
        if item.candidate is not None and item.source != "refinement":
            self._pool.mark(item.candidate, visited=False)
        for observer in self._observers:
            observer.on_undo(self, item)
        return item

    # ------------------------------------------------------------------ helpers
    def _check_inside(self, trajectory, what: str) -> None:
        """Refuse an item that leaves the world's workspace (nothing is recorded)."""
        self._gate.check_inside(trajectory, what, self.world)

    def _mark(self, action: str, chosen: int | None) -> None:
        """Mark the latest state record, if still open, with the step that followed it."""
        if self._records and self._records[-1].action == "stop":
            self._records[-1].action, self._records[-1].chosen = action, chosen

    def _added(self, item: SessionItem) -> SessionItem:
        self._items.append(item)
        for observer in self._observers:
            observer.on_item(self, item)
        return item

    def __repr__(self) -> str:
        return (f"TeachingSession(n_candidates={len(self._pool)}, "
                f"visited={int(self._pool.visited.sum())}, "
                f"unc_max={self.unc_max:g}, human_demonstrations={self.human_demonstrations}, "
                f"explorations={self.explorations}, refinements={self.refinements}, "
                f"records={len(self._records)})")


def _kept(times) -> np.ndarray | None:
    """Time stamps as an item keeps them (the recorder has checked them): read-only."""
    if times is None:
        return None
    times = np.array(times, dtype=float)
    times.flags.writeable = False
    return times


def _chooser(value, make, kind: type, name: str) -> CandidateChooser:
    if isinstance(value, str):
        return make(value)
    if not isinstance(value, kind):
        raise ValueError(f"Expected {name} to be a name or a {kind.__name__}, got "
                         f"{type(value).__name__}")
    return value

