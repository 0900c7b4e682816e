"""What the page shows and does, over one skill store: the page's teaching logic in one place.

Reading: the state (goals coloured by ``unc(c)``, thesis §3.1.1; the next request of every
strategy, Alg. 2), a prediction with the safe-execution verdict (Alg. 1) and the heat map.
Writing: demonstrations, refinements (Alg. 4), self-exploration (Alg. 3), undo and redo, and the
goal set (:mod:`teachable.web.goals`). Demonstrations, corrections, requests and explorations go
through the page's one live teaching session (:mod:`teachable.web.live`); every change goes to the
store at once. Each method holds the page lock after at most :data:`LOCK_WAIT` seconds of
waiting, or answers :class:`Busy`.
"""

from __future__ import annotations

import dataclasses
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..gp.candidates import CandidateSet
from ..skill import Skill
from ..store import SkillStore, StoreError
from ..teaching.gate import Gate
from ..teaching.requests import REQUEST_STRATEGIES
from ..teaching.session import TeachingSession
from ..teaching.workspace import OutsideWorkspaceError
from ..worlds.drawing import DrawingWorkspace
from .cache import HeatmapGrids, LastAnswer
from .errors import Busy, Conflict
from .exploring import explore
from .goals import PageGoals
from .limits import (
    ALL_REQUESTS_GOALS,
    GOAL_RADIUS,
    LOCK_WAIT,
    MAX_GOALS,
    RETRY_AFTER,
    SHEET,
    STATE_HISTORY,
)
from .live import ItemGone, LiveSession
from .models import DemonstrationIn, ExploreIn, GoalIn, RefinementIn

__all__ = ["TeachingPage"]

#: The random stream of the page's requests (seeded with the page's seed and the event count).
REQUEST_STREAM = 2


def _shape_problem(store: SkillStore) -> str | None:
    """Why the page cannot teach the store's skill (contexts or trajectories not 2-D), or
    None."""
    for name, value in (("context", store.n_context_dims), ("trajectory", store.n_dims)):
        if value not in (None, 2):
            return (f"the page teaches 2-D drawing skills: expected a store with 2-D {name}s, "
                    f"got {value}-D {name}s")
    return None


class TeachingPage:
    """What the page shows and does, over one store (the app is a thin face over this).

    Parameters
    ----------
    store : SkillStore
        Of a skill with 2-D contexts and 2-D trajectories.
    goals : array-like, shape (K, 2)
        The page's goals until they are first edited: from then on the goal set lives in the
        store (:meth:`SkillStore.add_goals`), and a store whose goals were edited brings its
        own goal set, whatever ``goals`` says.
    unc_max : float
        The uncertainty trigger of safe execution and self-exploration.
    workspace : DrawingWorkspace
    seed : int
        Seeds the random request strategy and the exploration world, per event count, so that
        the same store state gives the same answers.
    max_goals : int
        Most goals on the page (its goal set and ``goals``).
    """

    def __init__(self, store: SkillStore, goals, unc_max: float,
                 workspace: DrawingWorkspace | None = None, seed: int = 0,
                 max_goals: int = MAX_GOALS) -> None:
        self.store = store
        self.workspace = workspace or DrawingWorkspace()
        #: The page's gate: its trigger, and the sheet every executed path must stay on.
        self.gate = Gate(unc_max, bounds=self.workspace.bounds)
        self.unc_max = self.gate.unc_max
        self.seed = int(seed)
        self.lock = threading.RLock()
        problem = _shape_problem(store)
        if problem is not None:
            raise ValueError(f"{problem} in {store.path}")
        config = store.config
        if config.get("n_dims") not in (None, 2):
            raise ValueError(f"the page teaches 2-D drawing skills: expected a store with 2-D "
                             f"trajectories, got n_dims = {config.get('n_dims')} in {store.path}")
        empty_skill = Skill.from_config({**config, "n_dims": 2})
        self._goals = PageGoals(store, goals, max_goals)
        #: The page's one teaching session, kept between requests.
        self.live = LiveSession(store, self.gate, empty_skill)
        self._heatmaps = HeatmapGrids()          # repeated heat maps and downloads: look-ups
        self._download = LastAnswer()
        self._item_rows: dict[int, dict] = {}    # active item id -> its ItemOut

    # ------------------------------------------------------------------ helpers
    @property
    def goals(self) -> np.ndarray:
        """The page's goals, shape (K, 2), as last read from the store."""
        return self._goals.contexts

    @contextmanager
    def _locked(self) -> Iterator[None]:
        """Hold the page lock (waiting at most LOCK_WAIT s), with the goal set read from the
        store (another process may have edited it): every request sees one goal set."""
        if not self.lock.acquire(timeout=LOCK_WAIT):
            raise Busy(f"the page is busy with other requests (waited {LOCK_WAIT:g} s): retry "
                       f"in {RETRY_AFTER} s")
        try:
            problem = _shape_problem(self.store)     # another process may have recorded
            if problem is not None:
                raise StoreError(f"{self.store.path.name}: {problem} (recorded by another "
                                 f"process, e.g. teachable import): serve a store of the 2-D "
                                 f"drawing skill")
            self._goals.sync()
            yield
        finally:
            self.lock.release()

    @property
    def skill(self) -> Skill:
        """The store's live skill (an empty 2-D one while the store is empty)."""
        return self.live.skill

    def session(self, used: np.ndarray | None = None) -> TeachingSession:
        """The live session, in step with the store (``used``: goals that count as visited
        besides those with data), its random request stream seeded by the event count."""
        self.live.reseed(REQUEST_STREAM, self.seed, self.n_events())
        return self.live.sync(self.goals, self._goals.revision, used)

    def n_events(self) -> int:
        """The id of the store's last event (0: none)."""
        history = self.store.history()
        return history[-1].id if history else 0

    def _goal_index(self, context: np.ndarray) -> int | None:
        return self._goals.index_of(context, GOAL_RADIUS)

    def _uncertainty(self, skill: Skill, context) -> float:
        return float(skill.uncertainty(np.asarray(context, float)[None])[0])

    # ------------------------------------------------------------------ reading
    def state(self, strategy: str = "max-uncertainty") -> dict:
        """The page's state (``StateOut``), from the live session: O(K m) after a new item
        (its candidate set gains one row), no fresh solves."""
        with self._locked():
            session = self.session()
            skill = session.skill
            K = len(self.goals)
            uncertainties = session.uncertainties if K else np.zeros(0)
            item_of_goal = self.live.goal_items()
            requests = _requests(session, strategy) if K else {
                name: None for name in REQUEST_STRATEGIES}
            certain = self._goal_verdict(session, uncertainties).certain
            goals = [{"index": i, "context": goal.tolist(), "uncertainty": float(u),
                      "certain": bool(sure), "has_data": bool(item >= 0),
                      "item_id": int(item) if item >= 0 else None}
                     for i, (goal, u, sure, item) in enumerate(
                         zip(self.goals, uncertainties, certain, item_of_goal, strict=True))]
            n_events = self.n_events()
            return {
                "store": self.store.path.name,
                "unc_max": self.unc_max,
                "workspace": self._workspace(),
                "goals": goals,
                "strategy": strategy,
                "strategies": list(REQUEST_STRATEGIES),
                "requests": requests,
                "next_request": requests[strategy],
                "all_certain": bool(K == 0 or certain.all()),
                "untrusted_fit": list(skill.untrusted_fit_),
                "mean_uncertainty": float(uncertainties.mean()) if K else 0.0,
                "items": self._item_list(skill),
                "n_events": n_events,
                "history": self._events(STATE_HISTORY),
                "undoable": self.store.undoable,
                "redoable": self.store.redoable,
            }

    def _item_list(self, skill: Skill) -> list[dict]:
        """The active items (``ItemOut``) in the skill's order; an item never changes, so each
        is read from the store once and kept while it is active."""
        ids = self.live.item_ids
        for item_id in ids:
            if item_id not in self._item_rows:
                item = self.store.item(item_id)
                self._item_rows[item_id] = {
                    "id": item.id, "source": item.source, "created": item.created,
                    "context": item.context.tolist(), "replaces": item.replaces,
                    "n_samples": int(item.trajectory.shape[0]),
                    "path": skill.encoder.to_phase(item.trajectory, item.times).tolist()}
        active = set(ids)
        for item_id in [i for i in self._item_rows if i not in active]:
            del self._item_rows[item_id]
        return [self._item_rows[item_id] for item_id in ids]

    def _goal_verdict(self, session: TeachingSession, uncertainties: np.ndarray):
        """The gate's whole verdict on the goals (uncertainty, trust and the sheet: a goal
        whose predicted path leaves the sheet is not certain)."""
        paths = session.predicted_means() if len(self.goals) else None
        return self.gate.judge(uncertainties, skill=session.skill, paths=paths)

    def _workspace(self) -> dict:
        ws = self.workspace
        return {"start": list(ws.start), "goal_low": list(ws.goal_low),
                "goal_high": list(ws.goal_high), "sheet": [list(SHEET[0]), list(SHEET[1])]}

    def _events(self, last: int | None = None) -> list[dict]:
        """The store's events (``EventOut``), oldest first; only the ``last`` ones if given."""
        events = self.store.history()
        return [{**dataclasses.asdict(event), "text": event.describe()}
                for event in (events if last is None else events[-last:])]

    def history(self) -> list[dict]:
        """Every event of the store's log, oldest first (``EventOut``)."""
        with self._locked():
            return self._events()

    def predict(self, x: float, y: float) -> dict:
        """The prediction for ``(x, y)`` and the gate's verdict on it. Where the skill does not
        know the goal (``unc >= unc_max``) the path shown is its prediction conditioned on
        starting at the start square and ending at the goal (the ProMP via-points of
        :meth:`Prediction.condition`; its ``unc`` is unchanged): the path a demonstration is
        asked for, not one the gate would run."""
        with self._locked():
            skill = self.skill
            context = np.array([x, y], dtype=float)
            prediction = skill.predict(context)
            verdict = self.gate.judge(prediction.uncertainty, skill=skill,
                                      paths=prediction.mean[None])
            certain = bool(verdict.certain[0])
            message = self._verdict_message(skill, prediction, verdict)
            shown = prediction if verdict.below[0] else self._start_to_goal(skill, prediction,
                                                                            context)
            item = self._item_near(context)
            return {"context": context.tolist(), "mean": shown.mean.tolist(),
                    "std": shown.std.tolist(), "uncertainty": prediction.uncertainty,
                    "unc_max": self.unc_max, "verdict": "execute" if certain else "ask",
                    "message": message, "goal_index": self._goal_index(context),
                    "item_id": item}

    def _start_to_goal(self, skill: Skill, prediction, context: np.ndarray):
        """``prediction`` through the start square at phase 0 and, unless the skill already
        passes through its context (``context_phase``), through the goal at phase 1."""
        shown = prediction.condition(0.0, self.workspace.start)
        return shown if skill.context_phase is not None else shown.condition(1.0, context)

    def _item_near(self, context: np.ndarray) -> int | None:
        """The id of the active item nearest ``context`` within GOAL_RADIUS, or None."""
        skill = self.skill
        if len(skill) == 0:
            return None
        distance = np.linalg.norm(skill.contexts - context[None], axis=1)
        best = int(np.argmin(distance))
        return int(self.store.item_ids[best]) if distance[best] <= GOAL_RADIUS else None

    def _verdict_message(self, skill: Skill, prediction, verdict) -> str:
        """Why the gate executes or asks first, in the gate's own terms."""
        below = bool(verdict.below[0])
        relation = "<" if below else ">="
        message = (f"unc = {prediction.uncertainty:.3f} {relation} unc_max = "
                   f"{self.unc_max:g}: "
                   + ("execute the predicted path" if verdict.certain[0]
                      else "ask for a demonstration first"))
        if below and not verdict.trusted:
            message += (" (the model's last fit is not trusted: "
                        + "; ".join(skill.untrusted_fit_) + ")")
        elif below and not verdict.inside[0]:
            try:
                self.gate.check_inside(prediction.mean, "the predicted path")
            except OutsideWorkspaceError as refusal:
                message += f" (the gate refuses it: {refusal})"
        return message

    def heatmap(self, n: int) -> dict:
        with self._locked():
            skill = self.skill
            (x0, y0), (x1, y1) = SHEET
            xs = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
            ys = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
            grid = np.column_stack([np.tile(xs, n), np.repeat(ys, n)])

            def compute(candidates: CandidateSet) -> dict:
                values = candidates.uncertainty().reshape(n, n)
                # the colour scale: from a demonstrated context (s^2 = 0) to the prior
                low = float(skill.uncertainty_from_weight_variance(0.0)[0])
                prior = skill.gp.kernel_diag(np.zeros((1, 2)))
                high = float(skill.uncertainty_from_weight_variance(prior)[0])
                return {"x": xs.tolist(), "y": ys.tolist(), "uncertainty": values.tolist(),
                        "unc_max": self.unc_max, "low": low, "high": max(high, low)}

            return self._heatmaps.answer(skill, n, grid, self.n_events(), compute)

    def _revision(self) -> tuple:
        """What the store's file holds, as far as the page can change it: the log (its last
        event) and the goal set (its ids)."""
        return self.n_events(), self._goals.revision

    def download(self) -> bytes:
        """A consistent copy of the store (SQLite's backup), written to a temporary file that
        is deleted before this returns; kept until the store changes, so a repeated download
        costs a look-up."""
        def backup() -> bytes:
            with tempfile.TemporaryDirectory(prefix="teachable-download-") as folder:
                return self.store.backup(Path(folder) / "store.db").read_bytes()

        with self._locked():
            return self._download.get(self._revision(), backup)

    # ------------------------------------------------------------------ writing
    def _record_out(self, item_id: int, source: str, context: np.ndarray, replaces,
                    before: float) -> dict:
        return {"id": item_id, "source": source, "context": context.tolist(),
                "replaces": replaces, "goal_index": self._goal_index(context),
                "uncertainty_before": before,
                "uncertainty_after": self._uncertainty(self.skill, context),
                "n_items": len(self.store)}

    def demonstrate(self, body: DemonstrationIn) -> dict:
        """A human demonstration, through the live session (a goal's context counts as that
        goal)."""
        with self._locked():
            session = self.session()
            context = np.array(body.context, dtype=float)
            before = self._uncertainty(session.skill, context)
            item = session.demonstrate(context, body.trajectory, body.times)
            return self._record_out(item.id, "human", context, None, before)

    def refine(self, body: RefinementIn) -> dict:
        """Alg. 4 through the live session (:meth:`TeachingSession.correct`): the correction
        replaces the item of exactly its context, or is recorded as a human demonstration when
        the context has none. With ``replaces`` it corrects that item, at the item's own
        context (which must lie within GOAL_RADIUS of ``context``)."""
        with self._locked():
            session = self.session()
            context = np.array(body.context, dtype=float)
            before = self._uncertainty(session.skill, context)
            if body.replaces is not None:
                context = self._context_of(session, body.replaces, context)
            try:
                item = session.correct(context, body.trajectory, body.times)
            except ItemGone as gone:
                what = (f"replaces: item {gone.item_id}" if body.replaces is not None else
                        f"context: the item at {context.tolist()} (id {gone.item_id})")
                raise Conflict(f"{what} was undone or replaced meanwhile (by another server on "
                               f"this store?); active items: {list(gone.active)}") from None
            if item.replaced is None:   # no data there: recorded as a demonstration
                return self._record_out(item.id, "human", context, None, before)
            replaces = self.live.item_ids[item.replaced]
            return self._record_out(item.id, "refinement", context, replaces, before)

    def _context_of(self, session: TeachingSession, item_id: int,
                    context: np.ndarray) -> np.ndarray:
        """The context of active item ``item_id`` (as the session's skill holds it), checked to
        lie within GOAL_RADIUS of the ``context`` the correction was drawn for."""
        ids = self.live.item_ids
        if item_id not in ids:
            raise Conflict(f"replaces: expected the id of an active item (one of {list(ids)}), "
                           f"got {item_id}")
        own = session.skill.demonstrations[ids.index(item_id)].context
        if np.linalg.norm(own - context) > GOAL_RADIUS:
            raise Conflict(f"replaces: item {item_id} is at {own.tolist()}, not within "
                           f"{GOAL_RADIUS:g} cm of context {context.tolist()}")
        return own

    def explore(self, body: ExploreIn) -> dict:
        """Alg. 3 through the live session (:func:`teachable.web.exploring.explore`)."""
        with self._locked():
            return explore(self, body)

    def undo(self) -> dict:
        with self._locked():
            item = self.store.undo()
            if item is None:
                raise Conflict("nothing to undo: the store has no item that is not undone yet")
            return {"undone": item.id, "source": item.source, "context": item.context.tolist(),
                    "restored": item.replaces, "n_items": len(self.store)}

    def redo(self) -> dict:
        with self._locked():
            item = self.store.redo()
            if item is None:
                raise Conflict("nothing to redo: no item was undone since the last new item")
            # Which undone item came back is read from the log, not guessed before the redo:
            # another server may have undone or redone in between.
            redone = next(event.redoes for event in reversed(self.store.history())
                          if event.id == item.id)
            self.live.redone(redone, item.id)
            return {"redone": redone, "id": item.id, "source": item.source,
                    "context": item.context.tolist(), "replaces": item.replaces,
                    "n_items": len(self.store)}

    def add_goal(self, body: GoalIn) -> dict:
        with self._locked():
            self._goals.add(np.array(body.context, dtype=float))
            return {"goals": self.goals.tolist()}

    def remove_goal(self, index: int) -> dict:
        with self._locked():
            self._goals.remove(index)
            return {"goals": self.goals.tolist()}


def _requests(session: TeachingSession, strategy: str) -> dict[str, int | None]:
    """Alg. 2: the goal each request strategy asks a demonstration for (None: all certain, or
    none left without data). The integrated-variance request costs O(K^2 (m + T)): it is
    listed for at most ALL_REQUESTS_GOALS goals, or when it is ``strategy``."""
    K = len(session.candidates)
    return {name: session.next_request(name) for name in REQUEST_STRATEGIES
            if name != "integrated-variance" or K <= ALL_REQUESTS_GOALS or name == strategy}
