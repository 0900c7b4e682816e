"""ASGI middleware of the page that is not about who may talk to it: the body limit and HEAD."""

from __future__ import annotations

import asyncio
import time

from .errors import error_response
from .limits import BODY_TIMEOUT, MAX_BODY_BYTES, MAX_SEPARATORS

__all__ = ["BodyLimit", "HeadAsGet"]


class BodyLimit:
    """ASGI middleware: refuse request bodies over ``limit`` bytes (read at most ``limit + 1``
    bytes, whatever Content-Length claims) or with more than ``separators`` commas (before
    the JSON is parsed, so that a body of 90,000 keys costs a byte count) with 413, and a body
    that has not arrived whole within ``timeout`` seconds with 408."""

    def __init__(self, app, limit: int = MAX_BODY_BYTES,
                 separators: int = MAX_SEPARATORS, timeout: float = BODY_TIMEOUT) -> None:
        self.app = app
        self.limit = limit
        self.separators = separators
        self.timeout = timeout

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        declared = headers.get(b"content-length", b"0")
        if declared.isdigit() and int(declared) > self.limit:
            await self._refuse(scope, receive, send, f"{int(declared)} bytes declared")
            return
        chunks, size, more = [], 0, True
        deadline = time.monotonic() + self.timeout
        while more:
            try:
                message = await asyncio.wait_for(receive(), deadline - time.monotonic())
            except TimeoutError:
                await error_response(408, "request timeout", f"body: expected the whole body "
                                     f"within {self.timeout:g} s, got {size} bytes")(
                    scope, receive, send)
                return
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.limit:
                await self._refuse(scope, receive, send, f"more than {self.limit} bytes sent")
                return
            chunks.append(chunk)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        commas = body.count(b",")
        if commas > self.separators:
            await self._refuse(scope, receive, send, f"{commas} commas", "list items and fields")
            return
        sent = False

        async def replay():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _refuse(self, scope, receive, send, got: str, what: str = "bytes") -> None:
        limit = self.limit if what == "bytes" else self.separators
        response = error_response(413, "request too large",
                                  f"body: expected at most {limit} {what}, got {got}")
        await response(scope, receive, send)


class HeadAsGet:
    """ASGI middleware: answer ``HEAD`` as ``GET`` without the body (same status and headers),
    for every route that answers ``GET``."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] != "HEAD":
            await self.app(scope, receive, send)
            return

        async def send_headers_only(message):
            if message["type"] == "http.response.body":
                message = {**message, "body": b""}
            await send(message)

        await self.app({**scope, "method": "GET"}, receive, send_headers_only)
