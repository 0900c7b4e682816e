"""The page's self-exploration (thesis Alg. 3) through its live teaching session, and what it
tells the user: which goals it executed, which the gate refused, and why it stopped.

A goal counts as done with once it has data: the nearest item within the goal radius, or the
self-explored item executed for it (:class:`~teachable.web.live.LiveSession`). So a goal is
explored once, not again on the next click, and a stop ("no goal without data is certain
enough") holds until the store changes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..teaching.session import TeachingSession
from ..teaching.workspace import OutsideWorkspaceError
from ..worlds.drawing import DrawingWorld
from .models import ExploreIn

if TYPE_CHECKING:  # pragma: no cover
    from .page import TeachingPage

__all__ = ["explore"]

#: The random stream of the exploration world (the page's requests use stream 2).
EXPLORATION_STREAM = 3


def explore(page: TeachingPage, body: ExploreIn) -> dict:
    """Alg. 3, ``body.steps`` iterations over the page's goals (``ExploreOut``): execute the
    most uncertain goal still below the trigger (through the gate) in the drawing world, and
    record (reached end point, executed path) as an exploration item. Stops early when no goal
    is left without data, or none is certain enough (then ``request`` is the goal the robot asks
    a human for); ``stopped`` says which, in the gate's terms. A goal the gate refuses (its
    certain path leaves the sheet, or its execution did) is skipped and listed in ``refused``;
    it takes no step, since nothing was learned. Every item recorded is in ``added``, also when
    a later step fails (``stopped`` then says why). The caller holds the page lock."""
    used = np.zeros(len(page.goals), dtype=bool)
    world = DrawingWorld(page.workspace, random_state=np.random.default_rng(
        [page.seed, EXPLORATION_STREAM, page.n_events()]))
    added, refused, stopped, request = [], [], None, None
    while len(added) < body.steps:
        session = page.session(used)
        try:
            step = _step(page, session, world, used, body.strategy)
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


def _step(page: TeachingPage, session: TeachingSession, world: DrawingWorld,
          used: np.ndarray, strategy: str) -> dict | tuple[str, int | None]:
    """One step of Alg. 3: the item added (``ExploredOut``), the goal the gate refused
    (``RefusedOut``), or why it stopped and the goal to ask for. Marks the goal tried in
    ``used``."""
    if len(page.goals) == 0:
        return "there are no goals", None
    if not session.available.any():
        refused = np.flatnonzero(used & (page.live.goal_items() < 0)).tolist()
        return "every goal has data (demonstrated, or explored by the robot)" + (
            f" but goals {refused}, which the gate refused: demonstrate there" if refused
            else ""), None
    if len(session.skill) == 0:
        request = session.next_request(strategy)
        return f"there are no items yet: demonstrate goal {request} first", request
    j = session.next_exploration()
    if j is None:
        return _why_not(session, strategy), session.next_request(strategy)
    used[j] = True
    session.world = world
    try:
        gated, item = session.explore(j)        # through the gate: certain, full speed
    except OutsideWorkspaceError as refusal:    # nothing learned: skip the goal
        return {"goal_index": j, "goal": page.goals[j].tolist(),
                "uncertainty": float(session.uncertainties[j]), "reason": str(refusal)}
    finally:
        session.world = None
    page.live.aimed(item.id, page.goals[j])
    return {"id": item.id, "goal_index": j, "goal": page.goals[j].tolist(),
            "reached": gated.execution.reached.tolist(),
            "uncertainty_before": gated.uncertainty,
            "uncertainty_after": float(session.uncertainties[j])}


def _why_not(session: TeachingSession, strategy: str) -> str:
    """Why no goal without data can be explored, in the gate's terms, and whom to ask."""
    request = session.next_request(strategy)
    ask = (f": demonstrate goal {request} first" if request is not None else
           ": every goal is certain (the gate's stopping rule)")
    if not session.gate.trusts(session.skill):
        return ("the gate trusts no prediction while the model's last fit is not trusted ("
                + "; ".join(session.skill.untrusted_fit_) + ")" + ask)
    available = np.flatnonzero(session.available)
    uncertainties = session.uncertainties[available]
    best = int(np.argmin(uncertainties))
    return (f"no goal without data is certain enough to explore: the least uncertain, goal "
            f"{available[best]}, has unc = {uncertainties[best]:.3f} >= unc_max = "
            f"{session.unc_max:g}" + ask)
