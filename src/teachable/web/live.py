"""The page's one live :class:`~teachable.teaching.session.TeachingSession` over its store.

Every demonstration, correction, request and exploration of the page goes through this session,
and its candidate set (the page's goals, thesis §3.1) is kept between requests: after a new item
its solves gain one row, O(K m), instead of the O(K m^2) of fresh solves. The session teaches the
store's live skill, which the store brings up to date with other processes' writes; the candidate
set follows the skill's GP through its change log. The session is rebuilt only when it cannot
follow: the store rebuilt its skill (a new object), or the goal set changed.

Which goals have data is read from the store on every request: a goal has the nearest active
item within :data:`~teachable.web.limits.GOAL_RADIUS`, or else the active self-explored item that
was executed for it (its reached end point may lie farther away). Which goal an exploration aimed
at is known to this server only (the store keeps the item, not its aim).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..skill import Skill
from ..store import SkillStore
from ..teaching.gate import Gate
from ..teaching.recorders import StoreRecorder
from ..teaching.session import TeachingSession
from .errors import Conflict
from .limits import GOAL_RADIUS

__all__ = ["LiveSession", "ItemGone"]


class ItemGone(Conflict):
    """The item a correction was to replace was undone or replaced meanwhile (by another
    process on the store)."""

    def __init__(self, item_id: int, active: tuple[int, ...]) -> None:
        super().__init__(f"item {item_id} was undone or replaced meanwhile (by another server "
                         f"on this store?); active items: {list(active)}")
        self.item_id = item_id
        self.active = active


class PageRecorder(StoreRecorder):
    """Records a live session's items into the store.

    A correction where the context has no data is recorded as a human demonstration; one that
    replaces an item replaces the item that the session's skill held at that index when the page
    last read the store (:attr:`item_ids`), never whatever the index names after another
    process's write; if that item is no longer active, :class:`ItemGone` is raised and nothing
    is recorded.

    Parameters
    ----------
    store : SkillStore
    skill : Skill
        The session's skill: ``store.skill``, or an empty skill while the store is empty.
    """

    def __init__(self, store: SkillStore, skill: Skill) -> None:
        super().__init__(store)
        self._session_skill = skill
        #: The store's active item ids as last read, in the skill's index order.
        self.item_ids: tuple[int, ...] = ()

    @property
    def skill(self) -> Skill:
        return self._session_skill

    def add(self, context, trajectory, source, times=None, candidates=None,
            noise_scale=1.0) -> int:
        # A correction where no data is (Alg. 4) is a human's demonstration: the store
        # records new items as "human" or "exploration" only.
        source = "human" if source == "refinement" else source
        return super().add(context, trajectory, source, times, candidates, noise_scale)

    def replace(self, index, trajectory, context, times=None, noise_scale=None) -> int:
        replaces = self.item_ids[index]
        try:
            item_id = self.store.record_refinement(replaces, trajectory, context=context,
                                                   times=times, noise_scale=noise_scale)
        except ValueError:
            active = self.store.item_ids
            if replaces in active:
                raise                                   # the data, not a race
            raise ItemGone(replaces, active) from None
        self._undo.append(item_id)
        return item_id


class LiveSession:
    """The page's teaching session, kept between requests and brought up to date each time.

    Parameters
    ----------
    store : SkillStore
    gate : Gate
        The page's gate (trigger, stopping rule, the sheet).
    empty_skill : Skill
        The 2-D skill taught while the store is empty and its own skill has no trajectory
        size yet.
    """

    def __init__(self, store: SkillStore, gate: Gate, empty_skill: Skill) -> None:
        self.store = store
        self.gate = gate
        self._empty_skill = empty_skill
        # One generator, reseeded per request (reseed): the same store state, the same answers.
        self._rng = np.random.default_rng()
        self._session: TeachingSession | None = None
        self._recorder: PageRecorder | None = None
        self._goals_key: tuple | None = None
        self._goal_items = np.zeros(0, dtype=int)
        self._aims: dict[int, np.ndarray] = {}   # exploration item id -> the goal it aimed at
        #: How often the session was built (a new skill object or a new goal set).
        self.n_builds = 0

    @property
    def skill(self) -> Skill:
        """The store's live skill (an empty 2-D one while the store has no trajectory size)."""
        skill = self.store.skill
        return skill if len(skill) or skill.n_dims is not None else self._empty_skill

    @property
    def item_ids(self) -> tuple[int, ...]:
        """The store's active item ids as read by the last :meth:`sync`."""
        return () if self._recorder is None else self._recorder.item_ids

    def sync(self, goals: np.ndarray, goals_revision, used: np.ndarray | None = None
             ) -> TeachingSession:
        """The session, in step with the store and over ``goals``, shape (K, 2).

        Its visited goals are those with data (:meth:`goal_items`), and ``used`` (shape (K,)
        of bool) besides, e.g. the goals one exploration request has tried already. Costs
        O(m log m + K log m) when neither the skill object nor the goals changed (the
        candidate set follows the GP on its own); a rebuild costs O(K m^2).
        """
        skill = self.skill
        key = (goals_revision, goals.tobytes())
        session = self._session
        if session is None or session.skill is not skill or key != self._goals_key:
            self._recorder = PageRecorder(self.store, skill)
            session = self._session = TeachingSession(
                skill, goals if len(goals) else None, gate=self.gate,
                random_state=self._rng, recorder=self._recorder)
            self._goals_key = key
            self.n_builds += 1
        self._recorder.item_ids = self.store.item_ids
        self._goal_items = self._items_of(skill, goals)
        visited = self._goal_items >= 0
        session.visited = visited if used is None else visited | used
        return session

    def goal_items(self) -> np.ndarray:
        """The item id that is each goal's data (-1: none), shape (K,), as of :meth:`sync`."""
        return self._goal_items.copy()

    def _items_of(self, skill: Skill, goals: np.ndarray) -> np.ndarray:
        ids = np.full(len(goals), -1)
        item_ids = self._recorder.item_ids
        if len(goals) == 0 or len(skill) == 0:
            return ids
        # the nearest item within GOAL_RADIUS (inclusive): O((m + K) log m)
        distance, nearest = cKDTree(skill.contexts).query(
            goals, distance_upper_bound=np.nextafter(GOAL_RADIUS, np.inf))
        near = np.isfinite(distance)
        ids[near] = np.asarray(item_ids)[nearest[near]]
        active = set(item_ids)
        for item_id, aim in self._aims.items():
            if item_id not in active:
                continue
            hits = np.flatnonzero(np.all(goals == aim, axis=1))
            for j in hits:
                if ids[j] < 0:
                    ids[j] = item_id
        return ids

    def aimed(self, item_id: int, goal: np.ndarray) -> None:
        """Remember that exploration item ``item_id`` was executed for ``goal``."""
        self._aims[int(item_id)] = np.array(goal, dtype=float)

    def redone(self, undone: int, item_id: int) -> None:
        """A redo recorded the undone item ``undone`` again as ``item_id``: it keeps its aim."""
        if undone in self._aims:
            self._aims[int(item_id)] = self._aims[undone]

    def reseed(self, stream: int, seed: int, n_events: int) -> None:
        """Reseed the session's random stream with ``(seed, stream, n_events)``: the same store
        state gives the same random choices."""
        self._rng.bit_generator.state = np.random.PCG64([seed, stream, n_events]).state
