"""The bounds of the page's API: every input size, every wait and every answer is capped here.

Each limit is the answer to one way a client could make the server work, wait or send without
end: a body, a trajectory, a goal set, an exploration run, an error list, a lock wait.
"""

from __future__ import annotations

#: Most samples in one trajectory (a 10 s stroke at 500 Hz).
MAX_SAMPLES = 5000
#: Most bytes in one request body (a 5000-sample trajectory with time stamps is about 300 kB).
MAX_BODY_BYTES = 1 << 20
#: Most commas in one request body: a bound on its list items and fields, checked before the
#: JSON is parsed (a 5000-sample trajectory with time stamps has about 15,000).
MAX_SEPARATORS = 3 * MAX_SAMPLES + 100
#: Every coordinate (cm) must lie in [-COORDINATE_LIMIT, COORDINATE_LIMIT].
COORDINATE_LIMIT = 1000.0
#: Most seconds a time stamp may have.
TIME_LIMIT = 1e6
#: Most goals on the page (``--goals`` included, and a store's own goal set).
MAX_GOALS = 100
#: Most goals for which the state lists the integrated-variance request besides the chosen
#: strategy's (that request costs O(K^2 (m + T)), every other part of the state O(K m)).
ALL_REQUESTS_GOALS = MAX_GOALS
#: Most self-exploration steps one request may run.
MAX_EXPLORE_STEPS = 50
#: Largest heat map side (cells).
MAX_HEATMAP = 100
#: An item whose context lies within this distance (cm) of a goal is that goal's data.
GOAL_RADIUS = 0.25
#: The sheet (cm): goals must lie on it, and the heat map covers it.
SHEET = ((0.0, 0.0), (10.0, 10.0))
#: How far (cm) a demonstrated or refined path may leave the sheet (the drawing world's
#: workspace margin).
SHEET_MARGIN = 1.0
#: Events of the history sent with the state (all of them: ``GET /api/history``).
STATE_HISTORY = 50
#: Most entries in the ``errors`` list of a 422 answer (the rest are counted, not listed).
MAX_ERRORS = 20
#: Most characters of an error's ``message`` (longer ones are cut and marked).
MAX_MESSAGE_CHARS = 2000
#: Most seconds a request waits for the page (another request of this server) or for the
#: store's write lock (another process) before it is answered 409 with ``Retry-After``.
LOCK_WAIT = 1.0
#: Seconds a client is told to wait (``Retry-After``) when the page or the store was busy.
RETRY_AFTER = 1
#: Most seconds uvicorn waits for open requests after SIGTERM or Ctrl+C (more than the two lock
#: waits a request may have, so that a waiting request gets its answer, not a cancellation).
SHUTDOWN_GRACE = 2.5
#: Most seconds a connection may take to send a request's headers (from its opening, or from
#: the end of its previous answer); then the server closes it (against slow-header clients).
HEADER_TIMEOUT = 5.0
#: Most seconds a request's body may take to arrive whole (then 408).
BODY_TIMEOUT = 10.0
#: Most connections open at once (fewer when the open-file limit is low: a quarter of it); one more
#: closes the connection that has waited longest for its request's headers.
MAX_CONNECTIONS = 64
