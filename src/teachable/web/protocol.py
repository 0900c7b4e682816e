"""The HTTP/1.1 connection of ``teachable serve``: uvicorn's h11 protocol with a deadline for a
request's headers, a bound on open connections, and JSON answers to what the parser refuses.

uvicorn waits for a request's headers without end and answers a request h11 cannot parse with
``400 text/plain``. This protocol

* closes a connection that has not sent a complete request head within :data:`HEADER_TIMEOUT`
  seconds of its opening (or of the end of its previous answer), so slow-header clients cannot
  hold connections and file descriptors;
* keeps at most :func:`connection_limit` connections open: one more closes the connection that
  has waited longest for its request's headers or body (a connection whose request runs is
  never closed; a body has :data:`~teachable.web.limits.BODY_TIMEOUT` seconds, see
  :class:`~teachable.web.middleware.BodyLimit`), so that new clients, the teacher's page among
  them, are still served;
* answers a request h11 refuses (two ``Host`` headers, no ``Host`` in HTTP/1.1, a bad
  ``Content-Length``, a header block over h11's 16 kB) with the page's JSON error shape,
  ``{"error": "invalid HTTP request", "message": "HTTP: ..."}``, status 400 (431 for headers too
  large), then stops sending and discards what still arrives for a moment before closing, so
  that the client reads the answer instead of a reset connection.
"""

from __future__ import annotations

import json
import resource
import time
from http import HTTPStatus

import h11
from h11._connection import DEFAULT_MAX_INCOMPLETE_EVENT_SIZE
from uvicorn.protocols.http.h11_impl import H11Protocol

from .limits import HEADER_TIMEOUT, MAX_CONNECTIONS

__all__ = ["GuardedH11Protocol", "connection_limit", "ACCEPT_BATCH"]

#: Seconds a refused connection is still read (and the data discarded) before it is closed.
LINGER = 1.0


#: Most connections accepted in one turn of the event loop (uvicorn's ``backlog``, also the
#: listening socket's queue): a burst of connections is accepted in steps of this size, so the
#: connection bound acts before the open-file limit is reached.
ACCEPT_BATCH = 32


def connection_limit() -> int:
    """:data:`MAX_CONNECTIONS`, or a quarter of the process's open-file limit if that is lower
    (the rest is left to a burst of accepts, to the store, the log and the worker threads)."""
    soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft == resource.RLIM_INFINITY:
        return MAX_CONNECTIONS
    return max(4, min(MAX_CONNECTIONS, soft // 4))


class _Connection(h11.Connection):
    """An h11 connection that keeps the last protocol error it raised (uvicorn drops it)."""

    last_error: h11.RemoteProtocolError | None = None

    def next_event(self):
        try:
            return super().next_event()
        except h11.RemoteProtocolError as error:
            self.last_error = error
            raise


class GuardedH11Protocol(H11Protocol):
    """uvicorn's :class:`H11Protocol` with a header deadline, a connection bound and JSON
    parser errors (see the module notes). Pass it as ``uvicorn.Config(http=...)``."""

    #: Most connections open at once (set from :func:`connection_limit` by ``serve``).
    limit = MAX_CONNECTIONS

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        size = self.config.h11_max_incomplete_event_size
        self.conn = _Connection(h11.SERVER, DEFAULT_MAX_INCOMPLETE_EVENT_SIZE if size is None
                                else size)
        self.waiting_since: float | None = None      # waiting for a request head since
        self._header_timer = None
        self.body_since = 0.0                         # the current request's head arrived at
        self._lingering = False

    # ------------------------------------------------------------------ the header deadline
    def connection_made(self, transport) -> None:
        super().connection_made(transport)
        self._wait_for_headers()
        self._evict_over_limit()

    def _wait_for_headers(self) -> None:
        self._cancel_header_timer()
        self.waiting_since = time.monotonic()
        self._header_timer = self.loop.call_later(HEADER_TIMEOUT, self._headers_too_slow)

    def _cancel_header_timer(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
            self._header_timer = None
        self.waiting_since = None

    def _headers_too_slow(self) -> None:
        self._header_timer = None
        if self.waiting_since is not None and not self.transport.is_closing():
            self.transport.close()

    def handle_events(self) -> None:
        cycle = self.cycle
        super().handle_events()
        if self.cycle is not cycle and self.cycle is not None:   # a request head arrived
            self._cancel_header_timer()
            self.body_since = time.monotonic()

    def _waiting_since(self) -> float | None:
        """Since when this connection waits for a request's head or body (None: its request
        has arrived, or is being answered)."""
        if self.waiting_since is not None:
            return self.waiting_since
        cycle = self.cycle
        if cycle is not None and cycle.more_body and not cycle.response_started:
            return self.body_since
        return None

    def on_response_complete(self) -> None:
        if not self.transport.is_closing():
            self._wait_for_headers()             # the next request's head, on keep-alive
        super().on_response_complete()

    def connection_lost(self, exc) -> None:
        self._cancel_header_timer()
        super().connection_lost(exc)

    # ------------------------------------------------------------------ the connection bound
    def _evict_over_limit(self) -> None:
        """Close the connections that have waited longest for their headers or body while more
        than :attr:`limit` are open."""
        open_ = [c for c in self.connections
                 if isinstance(c, GuardedH11Protocol) and not c.transport.is_closing()]
        excess = len(open_) - self.limit
        if excess <= 0:
            return
        waiting = sorted((c for c in open_ if c._waiting_since() is not None),
                         key=lambda c: c._waiting_since())
        for connection in waiting[:excess]:
            connection.transport.close()

    # ------------------------------------------------------------------ parser errors
    def data_received(self, data: bytes) -> None:
        if self._lingering:
            return                               # a refused request's rest: discarded
        super().data_received(data)

    def send_400_response(self, msg: str) -> None:
        error = self.conn.last_error
        status = getattr(error, "error_status_hint", 400) if error is not None else 400
        reason = str(error) if error is not None else msg
        body = json.dumps({"error": "invalid HTTP request",
                           "message": f"HTTP: expected a well-formed HTTP/1.1 request, got one "
                                      f"the server's parser refuses ({reason[:200]})"}).encode()
        head = (f"HTTP/1.1 {status} {HTTPStatus(status).phrase}\r\n"
                f"content-type: application/json\r\ncontent-length: {len(body)}\r\n"
                f"connection: close\r\n\r\n").encode()
        self._cancel_header_timer()
        self.transport.write(head + body)
        self._lingering = True
        if self.transport.can_write_eof():
            self.transport.write_eof()
        self.loop.call_later(LINGER, self.transport.close)
