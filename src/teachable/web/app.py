"""The FastAPI app behind ``teachable serve``: a page and a JSON API over one skill store.

The page teaches the 2-D drawing skill of thesis §4.1 (start (5, 0), goals on a 10 x 10 cm sheet):
it shows each goal coloured by the robot's uncertainty (§3.1.1), a heat map of the uncertainty,
the goal the robot asks for next (Alg. 2, with a selectable strategy), the predicted path with its
band and the safe-execution verdict (Alg. 1), and lets the user draw demonstrations, drag the
predicted path to refine it (Alg. 4), run self-exploration steps (Alg. 3), undo, and download the
store. Every change goes to the store at once, so the page is the store's view: reload it, or
restart the server on the same file, and everything is still there.

The parts: :mod:`~teachable.web.models` (the JSON bodies), :mod:`~teachable.web.page` (what the
page does), :mod:`~teachable.web.goals` (its goal set), :mod:`~teachable.web.routes`,
:mod:`~teachable.web.security` (Host, Origin and token guards), :mod:`~teachable.web.middleware`,
:mod:`~teachable.web.errors` and :mod:`~teachable.web.limits`. See ``docs/web.md`` for the API.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from contextlib import asynccontextmanager
from pathlib import Path

try:
    from fastapi import FastAPI
    from fastapi.staticfiles import StaticFiles
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError(f"the browser page needs FastAPI, uvicorn and pydantic ({error}); "
                      f"install them with: pip install 'teachable[web]'") from None

from ..store import SkillStore
from ..worlds.drawing import DrawingWorkspace
from .defaults import N_GOALS, UNC_MAX, default_goals, default_skill_config
from .errors import install_error_handlers
from .goals import check_goals
from .limits import (
    COORDINATE_LIMIT,
    GOAL_RADIUS,
    LOCK_WAIT,
    MAX_BODY_BYTES,
    MAX_EXPLORE_STEPS,
    MAX_GOALS,
    MAX_SAMPLES,
    SHEET,
)
from .middleware import BodyLimit, HeadAsGet
from .page import TeachingPage
from .routes import STATIC, router
from .security import CrossSiteGuard, HostGuard, HostPolicy, SameOrigin, TokenGuard

__all__ = ["create_app", "open_or_create", "TeachingPage", "default_skill_config",
           "default_goals", "MAX_SAMPLES", "MAX_BODY_BYTES", "COORDINATE_LIMIT", "MAX_GOALS",
           "MAX_EXPLORE_STEPS", "GOAL_RADIUS", "SHEET"]


def open_or_create(store_path, skill_config: dict | None = None) -> SkillStore:
    """Open the store at ``store_path``, or create it with ``skill_config`` (default:
    :func:`~teachable.web.defaults.default_skill_config`) if the file does not exist. A write
    waits at most :data:`LOCK_WAIT` seconds for another process's write lock."""
    path = Path(store_path)
    store = SkillStore.open(path) if path.exists() else SkillStore.create(
        path, skill_config or default_skill_config())
    # SkillStore has no per-store wait yet: set SQLite's on this store's connection.
    store.busy_timeout = LOCK_WAIT
    store._db().execute(f"PRAGMA busy_timeout = {int(LOCK_WAIT * 1000)}")
    return store


def _check_real(value, name: str) -> float:
    """A finite positive float; strings, booleans and complex numbers are refused."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (
            0 < float(value) < float("inf")):
        raise ValueError(f"Expected {name} to be a finite number > 0, got {value!r}")
    return float(value)


def _check_count(value, name: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not (
            low <= value <= high):
        raise ValueError(f"Expected {name} to be an integer in [{low}, {high}], got {value!r}")
    return int(value)


def create_app(store_path, *, goals=None, n_goals: int = N_GOALS, seed: int = 0,
               unc_max: float | None = None, skill_config: dict | None = None,
               allowed_hosts: Sequence[str] | HostPolicy | None = None,
               token: str | None = None, max_goals: int = MAX_GOALS) -> FastAPI:
    """The FastAPI app of the page over the store at ``store_path``.

    Parameters
    ----------
    store_path : str or path-like
        Opened if it exists, otherwise created for ``skill_config``.
    goals : array-like, shape (K, 2), optional
        The page's goals, K <= ``max_goals`` (default: ``n_goals`` drawn reproducibly from ``seed``
        in the goal region of :class:`~teachable.worlds.drawing.DrawingWorkspace`).
    n_goals : int
        In [1, MAX_GOALS].
    seed : int
        >= 0.
    unc_max : float, optional
        Default :data:`~teachable.web.defaults.UNC_MAX` (0.2).
    skill_config : dict, optional
        For a new store; default :func:`~teachable.web.defaults.default_skill_config`.
    allowed_hosts : list of str or HostPolicy, optional
        ``Host`` names the server answers to (against DNS rebinding), e.g. ``["127.0.0.1",
        "localhost"]``, or a policy (:meth:`HostPolicy.for_binding`); default: any.
    token : str, optional
        If given, every request needs it (:class:`~teachable.web.security.TokenGuard`).
    max_goals : int
        Most goals on the page, >= 1 (default :data:`~teachable.web.limits.MAX_GOALS`, 100).
        The state's cost grows as O(K m) with K goals and m items, the memory of the page's
        session as O(K m) too.

    Returns
    -------
    FastAPI
        ``app.state.page`` is the :class:`TeachingPage`; the store is closed on shutdown.
    """
    seed = _check_count(seed, "seed", 0, 2**63 - 1)
    unc_max = _check_real(UNC_MAX if unc_max is None else unc_max, "unc_max")
    max_goals = _check_count(max_goals, "max_goals", 1, 2**31)
    workspace = DrawingWorkspace()
    goal_array = check_goals(default_goals(
        workspace, _check_count(n_goals, "n_goals", 1, max_goals), seed) if goals is None
        else goals, max_goals=max_goals)
    store = open_or_create(store_path, skill_config)
    try:
        page = TeachingPage(store, goal_array, unc_max, workspace, seed, max_goals)
    except BaseException:
        store.close()
        raise
    app = _new_app(store)
    app.state.page = page
    install_error_handlers(app)
    app.include_router(router)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    _add_guards(app, allowed_hosts, token)
    return app


def _add_guards(app: FastAPI, allowed_hosts, token: str | None) -> None:
    """The middleware, added innermost first: a request meets the Host guard, the token, the
    cross-site guard, the Origin guard, the body limit and HEAD handling, in this order."""
    app.add_middleware(HeadAsGet)
    app.add_middleware(BodyLimit, limit=MAX_BODY_BYTES)
    app.add_middleware(SameOrigin)
    app.add_middleware(CrossSiteGuard)
    if token is not None:
        app.add_middleware(TokenGuard, token=token)
    if allowed_hosts is not None:
        policy = (allowed_hosts if isinstance(allowed_hosts, HostPolicy)
                  else HostPolicy(allowed_hosts))
        app.add_middleware(HostGuard, policy=policy)


def _new_app(store: SkillStore) -> FastAPI:
    """An empty app that closes ``store`` on shutdown. No /docs or /redoc: their pages load
    scripts from a CDN, and nothing may be downloaded at run time (the schema is at
    /openapi.json)."""
    from .. import __version__

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        yield
        store.close()

    return FastAPI(title="teachable", version=__version__, lifespan=lifespan, docs_url=None,
                   redoc_url=None, description="Teach the 2-D drawing skill of thesis §4.1 in "
                                               "the browser. See docs/web.md.")
