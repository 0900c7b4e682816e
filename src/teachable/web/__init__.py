"""The browser page (``teachable serve``): teach the 2-D drawing skill of thesis §4.1 by hand.

A FastAPI app over a :class:`~teachable.store.SkillStore`: the page (``static/``) and a JSON API
under ``/api/`` that scripts can use as well. Needs the ``web`` extra
(``pip install 'teachable[web]'``); see ``docs/web.md``.
"""

from __future__ import annotations

__all__ = ["create_app"]


def create_app(*args, **kwargs):
    """The FastAPI app; see :func:`teachable.web.app.create_app` (imported lazily, so that
    ``import teachable.web`` works without FastAPI installed)."""
    from .app import create_app as _create_app

    return _create_app(*args, **kwargs)
