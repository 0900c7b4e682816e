"""What the page shows and does, over one skill store: the page's teaching logic in one place.

Reading: the state (goals coloured by ``unc(c)``, thesis §3.1.1; the next request of every
strategy, Alg. 2), a prediction with the safe-execution verdict (Alg. 1) and the heat map.
Writing: demonstrations, refinements (Alg. 4), self-exploration (Alg. 3), undo and redo, and the
goal set (:mod:`teachable.web.goals`). Every change goes to the store at once. Each method holds
the page lock after at most :data:`LOCK_WAIT` seconds of waiting, or answers :class:`Busy`.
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
from ..teaching.recorders import StoreRecorder
from ..teaching.requests import REQUEST_STRATEGIES
from ..teaching.session import TeachingSession
from ..teaching.workspace import OutsideWorkspaceError
from ..worlds.drawing import DrawingWorkspace, DrawingWorld
from .cache import HeatmapGrids, LastAnswer
from .errors import Busy, Conflict
from .goals import PageGoals
from .limits import GOAL_RADIUS, LOCK_WAIT, RETRY_AFTER, SHEET, STATE_HISTORY
from .models import DemonstrationIn, ExploreIn, GoalIn, RefinementIn

__all__ = ["TeachingPage"]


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
    """

    def __init__(self, store: SkillStore, goals, unc_max: float,
                 workspace: DrawingWorkspace | None = None, seed: int = 0) -> None:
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
        self._empty_skill = Skill.from_config({**config, "n_dims": 2})
        self._goals = PageGoals(store, goals)
        self._heatmaps = HeatmapGrids()          # repeated heat maps and downloads: look-ups
        self._download = LastAnswer()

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
        skill = self.store.skill
        return skill if len(skill) else self._empty_skill

    def _n_events(self) -> int:
        history = self.store.history()
        return history[-1].id if history else 0

    def _nearest_item(self, skill: Skill, contexts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each context: the id of the nearest active item within GOAL_RADIUS (or -1), and
        whether there is one."""
        ids = np.full(len(contexts), -1)
        if len(skill) == 0 or len(contexts) == 0:
            return ids, ids >= 0
        item_ids = np.array(self.store.item_ids)
        distance = np.linalg.norm(contexts[:, None, :] - skill.contexts[None, :, :], axis=2)
        nearest = np.argmin(distance, axis=1)
        near = distance[np.arange(len(contexts)), nearest] <= GOAL_RADIUS
        ids[near] = item_ids[nearest[near]]
        return ids, near

    def _goal_index(self, context: np.ndarray) -> int | None:
        return self._goals.index_of(context, GOAL_RADIUS)

    def _uncertainty(self, skill: Skill, context) -> float:
        return float(skill.uncertainty(np.asarray(context, float)[None])[0])

    def _session(self, skill: Skill, strategy: str, visited: np.ndarray, n_events: int,
                 world: DrawingWorld | None = None) -> TeachingSession:
        """A teaching session over the page's goals that records into the store; its random
        request strategy is seeded by the event count, so the same store state gives the
        same answers."""
        return TeachingSession(
            skill, self.goals, gate=self.gate, world=world, strategy=strategy,
            random_state=np.random.default_rng([self.seed, 2, n_events]), visited=visited,
            recorder=StoreRecorder(self.store) if skill is self.store.skill else None)

    def _request(self, name: str, skill: Skill, available: np.ndarray,
                 n_events: int) -> int | None:
        """Alg. 2: the goal the robot asks a demonstration for (None: all certain, or none
        left without data)."""
        if len(self.goals) == 0:
            return None
        return self._session(skill, name, ~available, n_events).next_request()

    # ------------------------------------------------------------------ reading
    def state(self, strategy: str = "max-uncertainty") -> dict:
        with self._locked():
            skill = self.skill
            n_events = self._n_events()
            uncertainties = (skill.uncertainty(self.goals) if len(self.goals)
                             else np.zeros(0))
            item_of_goal, has_data = self._nearest_item(skill, self.goals)
            requests = {name: self._request(name, skill, ~has_data, n_events)
                        for name in REQUEST_STRATEGIES}
            certain = self._goal_verdict(skill, uncertainties).certain
            goals = [{"index": i, "context": goal.tolist(), "uncertainty": float(u),
                      "certain": bool(sure), "has_data": bool(has),
                      "item_id": int(item) if has else None}
                     for i, (goal, u, sure, has, item) in enumerate(
                         zip(self.goals, uncertainties, certain, has_data, item_of_goal,
                             strict=True))]
            items = [{"id": item.id, "source": item.source, "created": item.created,
                      "context": item.context.tolist(), "replaces": item.replaces,
                      "n_samples": int(item.trajectory.shape[0]),
                      "path": skill.encoder.to_phase(item.trajectory, item.times).tolist()}
                     for item in self.store.items()]
            return {
                "store": self.store.path.name,
                "unc_max": self.unc_max,
                "workspace": self._workspace(),
                "goals": goals,
                "strategy": strategy,
                "strategies": list(REQUEST_STRATEGIES),
                "requests": requests,
                "next_request": requests[strategy],
                "all_certain": bool(len(self.goals) == 0 or certain.all()),
                "untrusted_fit": list(skill.untrusted_fit_),
                "mean_uncertainty": float(uncertainties.mean()) if len(self.goals) else 0.0,
                "items": items,
                "n_events": n_events,
                "history": self._events()[-STATE_HISTORY:],
                "undoable": self.store.undoable,
                "redoable": self.store.redoable,
            }

    def _goal_verdict(self, skill: Skill, uncertainties: np.ndarray):
        """The gate's whole verdict on the goals (uncertainty, trust and the sheet: a goal
        whose predicted path leaves the sheet is not certain)."""
        paths = skill.predict_mean(self.goals) if len(self.goals) else None
        return self.gate.judge(uncertainties, skill=skill, paths=paths)

    def _workspace(self) -> dict:
        ws = self.workspace
        return {"start": list(ws.start), "goal_low": list(ws.goal_low),
                "goal_high": list(ws.goal_high), "sheet": [list(SHEET[0]), list(SHEET[1])]}

    def _events(self) -> list[dict]:
        return [{**dataclasses.asdict(event), "text": event.describe()}
                for event in self.store.history()]

    def history(self) -> list[dict]:
        """Every event of the store's log, oldest first (``EventOut``)."""
        with self._locked():
            return self._events()

    def predict(self, x: float, y: float) -> dict:
        with self._locked():
            skill = self.skill
            context = np.array([x, y], dtype=float)
            prediction = skill.predict(context)
            verdict = self.gate.judge(prediction.uncertainty, skill=skill,
                                      paths=prediction.mean[None])
            certain = bool(verdict.certain[0])
            item, _ = self._nearest_item(skill, context[None])
            message = self._verdict_message(skill, prediction, verdict)
            return {"context": context.tolist(), "mean": prediction.mean.tolist(),
                    "std": prediction.std.tolist(), "uncertainty": prediction.uncertainty,
                    "unc_max": self.unc_max, "verdict": "execute" if certain else "ask",
                    "message": message, "goal_index": self._goal_index(context),
                    "item_id": int(item[0]) if item[0] >= 0 else None}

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

            return self._heatmaps.answer(skill, n, grid, self._n_events(), compute)

    def _revision(self) -> tuple:
        """What the store's file holds, as far as the page can change it: the log (its last
        event) and the goal set (its ids)."""
        return self._n_events(), self._goals.revision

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
        with self._locked():
            context = np.array(body.context, dtype=float)
            before = self._uncertainty(self.skill, context)
            item_id = self.store.record_demonstration(context, body.trajectory, body.times,
                                                      source="human")
            return self._record_out(item_id, "human", context, None, before)

    def refine(self, body: RefinementIn) -> dict:
        """Alg. 4: the correction replaces the data of its context (``replaces``, or the item
        within GOAL_RADIUS of the context); with no data there it is added as a demonstration."""
        with self._locked():
            skill = self.skill
            context = np.array(body.context, dtype=float)
            before = self._uncertainty(skill, context)
            replaces = body.replaces
            if replaces is None:
                item, near = self._nearest_item(skill, context[None])
                replaces = int(item[0]) if near[0] else None
            elif replaces not in self.store.item_ids:
                raise Conflict(f"replaces: expected the id of an active item (one of "
                               f"{list(self.store.item_ids)}), got {replaces}")
            if replaces is None:
                item_id = self.store.record_demonstration(context, body.trajectory, body.times,
                                                          source="human")
                return self._record_out(item_id, "human", context, None, before)
            try:
                item_id = self.store.record_refinement(replaces, body.trajectory,
                                                       context=context, times=body.times)
            except ValueError:
                if replaces in self.store.item_ids:
                    raise                           # the data, not a race
                what = (f"replaces: item {replaces}" if body.replaces is not None else
                        f"context: the item near {context.tolist()} (id {replaces})")
                raise Conflict(f"{what} was undone or replaced meanwhile (by another server on "
                               f"this store?); active items: {list(self.store.item_ids)}"
                               ) from None
            return self._record_out(item_id, "refinement", context, replaces, before)

    def explore(self, body: ExploreIn) -> dict:
        """Alg. 3, ``steps`` iterations over the page's goals: execute the most uncertain goal
        still below the trigger (through the safety gate) in the drawing world, and record
        (reached end point, executed path) as an exploration item. Stops early when no goal
        without data is left, or none is certain enough (then ``request`` is the goal the
        robot asks a human for). A goal the gate refuses (its certain path leaves the sheet, or
        its execution did) is skipped and listed in ``refused``; it takes no step, since
        nothing was learned. Every item recorded is in ``added``, also when a later step fails
        (``stopped`` then says why)."""
        with self._locked():
            world = DrawingWorld(self.workspace,
                                 random_state=np.random.default_rng([self.seed, 3,
                                                                     self._n_events()]))
            used = np.zeros(len(self.goals), dtype=bool)
            added, refused, stopped, request = [], [], None, None
            while len(added) < body.steps:
                try:
                    step = self._explore_step(world, used, body.strategy)
                except ValueError as error:     # the items recorded so far stay, and are said
                    if not added:
                        raise
                    step = (f"the next step failed ({error})", None)
                if isinstance(step, dict):
                    (refused if "reason" in step else added).append(step)
                    continue
                stopped, request = step
                break
            return {"steps_requested": body.steps, "added": added, "refused": refused,
                    "stopped": stopped, "request": request}

    def _explore_step(self, world: DrawingWorld, used: np.ndarray,
                      strategy: str) -> dict | tuple[str, int | None]:
        """One step of Alg. 3 through a teaching session: the item added (``ExploredOut``), the
        goal the gate refused (``RefusedOut``), or why it stopped and the goal to ask for.
        Marks the explored or refused goal in ``used``."""
        skill = self.skill
        if len(self.goals) == 0:
            return "there are no goals", None
        _, has_data = self._nearest_item(skill, self.goals)
        session = self._session(skill, strategy, has_data | used, self._n_events(), world)
        if not session.available.any():
            return "every goal has data", None
        j = session.next_exploration() if len(self.store) else None
        if j is None:
            request = session.next_request()
            why = ("there are no items yet" if not len(self.store) else
                   f"no goal without data is certain enough to explore (unc < "
                   f"{self.unc_max:g})")
            return f"{why}: demonstrate goal {request} first", request
        used[j] = True
        try:
            gated, item = session.explore(j)        # through the gate: certain, full speed
        except OutsideWorkspaceError as refusal:    # nothing learned: skip the goal
            return {"goal_index": j, "goal": self.goals[j].tolist(),
                    "uncertainty": float(session.uncertainties[j]), "reason": str(refusal)}
        return {"id": item.id, "goal_index": j, "goal": self.goals[j].tolist(),
                "reached": gated.execution.reached.tolist(),
                "uncertainty_before": gated.uncertainty,
                "uncertainty_after": self._uncertainty(self.skill, self.goals[j])}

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
