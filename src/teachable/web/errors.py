"""How the page's API answers what went wrong: one JSON shape, capped in size, without paths.

Every error is ``{"error": ..., "message": ..., "errors": [...]}``; ``message`` names the field,
what was expected and what came. A validation answer lists at most :data:`MAX_ERRORS` problems
(and counts the rest), every message is cut at :data:`MAX_MESSAGE_CHARS`, and no answer names a
folder of the server's machine: the store appears by its file name only.
"""

from __future__ import annotations

import logging
import re
import sqlite3
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException

from ..gp.solver import NotPositiveDefiniteError
from ..store import StoreError
from .limits import MAX_ERRORS, MAX_MESSAGE_CHARS, RETRY_AFTER

__all__ = ["Conflict", "Busy", "error_response", "install_error_handlers", "redact_paths"]

logger = logging.getLogger("teachable.web")


class Conflict(Exception):
    """A well-formed request the current state refuses (409)."""


class Busy(Exception):
    """The page or the store stayed locked longer than the wait allows (409, ``Retry-After``:
    the state refuses the request now, and will not in a moment)."""


# An absolute POSIX or Windows path of two or more parts (its last part is kept).
_ABSOLUTE_PATH = re.compile(r"(?<![\w.:/])(?:[A-Za-z]:\\|/)(?:[^\s/\\'\"]+[/\\])+([^\s/\\'\":,)]+)")


def redact_paths(text: str) -> str:
    """``text`` with every absolute path replaced by its last part (the file name)."""
    return _ABSOLUTE_PATH.sub(lambda match: match.group(1), text)


def _cut(text: str) -> str:
    text = redact_paths(text)
    if len(text) <= MAX_MESSAGE_CHARS:
        return text
    return text[:MAX_MESSAGE_CHARS - 30] + f" ... ({len(text)} characters in all)"


def error_response(status: int, error: str, message: str,
                   headers: dict[str, str] | None = None) -> JSONResponse:
    """The JSON answer ``{"error", "message"}`` (the message capped and without paths)."""
    return JSONResponse(status_code=status, headers=headers,
                        content={"error": error, "message": _cut(message)})


def _where(loc) -> str:
    parts = [str(p) for p in loc if p not in ("body", "query", "path")]
    text = ""
    for part in parts:
        text += f"[{part}]" if part.isdigit() else (f".{part}" if text else part)
    return text or "body"


def _describe(value) -> str:
    if isinstance(value, dict):
        keys = [key[:20] for key in list(value)[:6]]
        return f"an object with keys {keys}" if value else "an empty object"
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _entry(entry: dict) -> dict:
    where = _where(entry.get("loc", ()))
    message = str(entry.get("msg", "invalid")).removeprefix("Value error, ")
    got = _describe(entry.get("input"))
    if entry.get("type") == "missing":
        got = "nothing"
    elif entry.get("type") == "json_invalid":
        position = entry.get("loc", ("body", "?"))[-1]
        reason = (entry.get("ctx") or {}).get("error", "")
        where, message = "body", "expected a JSON document"
        got = f"invalid JSON at character {position} ({reason})"
    return {"field": where, "message": _cut(message), "got": got,
            "type": str(entry.get("type", ""))}


def validation_response(error: RequestValidationError) -> JSONResponse:
    """422 with the first :data:`MAX_ERRORS` problems listed and all of them counted."""
    found = error.errors()
    errors = [_entry(entry) for entry in found[:MAX_ERRORS]]
    lines = [f"{e['field']}: {e['message']}; got {e['got']}" for e in errors[:5]]
    more = f" (and {len(found) - 5} more)" if len(found) > 5 else ""
    return JSONResponse(status_code=422, content={
        "error": "invalid request", "message": _cut("; ".join(lines) + more),
        "errors": errors, "n_errors": len(found)})


def _is_locked(error: StoreError) -> bool:
    """Whether the store gave up waiting for another process's write lock."""
    cause = error.__context__
    if isinstance(cause, sqlite3.OperationalError):
        return "locked" in str(cause) or "busy" in str(cause)
    return "is locked by another process" in str(error)


def install_error_handlers(app: FastAPI) -> None:
    """Answer every exception with :func:`error_response` (a 500 only for a bug, logged)."""
    retry = {"Retry-After": str(RETRY_AFTER)}

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, error: RequestValidationError):
        return validation_response(error)

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, error: HTTPException):
        message = str(error.detail)
        if error.status_code == 400 and "parsing the body" in message:
            # FastAPI's answer to a body json.loads raised on (other than JSONDecodeError),
            # e.g. an integer literal of more than 4300 digits.
            message = f"body: expected a JSON document, got one that cannot be parsed ({message})"
        return error_response(error.status_code, "http", message, error.headers)

    @app.exception_handler(Conflict)
    async def conflict(request: Request, error: Conflict):
        return error_response(409, "conflict", str(error))

    @app.exception_handler(Busy)
    async def busy(request: Request, error: Busy):
        return error_response(409, "busy", str(error), retry)

    @app.exception_handler(StoreError)
    async def store_error(request: Request, error: StoreError):
        logger.warning("store error on %s %s: %s", request.method, request.url.path, error)
        if _is_locked(error):
            return error_response(409, "busy", f"the store {_store_name(request)} is locked by "
                                  f"another process: retry in {RETRY_AFTER} s", retry)
        return error_response(409, "store", str(error))

    @app.exception_handler(NotPositiveDefiniteError)
    async def not_positive_definite(request: Request, error: NotPositiveDefiniteError):
        return error_response(422, "skill refused the data", str(error))

    @app.exception_handler(ValueError)
    async def value_error(request: Request, error: ValueError):
        return error_response(422, "invalid value", str(error))

    @app.exception_handler(Exception)
    async def unexpected(request: Request, error: Exception):
        logger.exception("unexpected error on %s %s", request.method, request.url.path)
        return error_response(500, "internal",
                              f"unexpected {type(error).__name__}: see the server log")


def _store_name(request: Request) -> str:
    page = getattr(request.app.state, "page", None)
    return Path(page.store.path).name if page is not None else "store"
