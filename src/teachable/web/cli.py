"""``teachable serve``: the teaching page in the browser (needs the ``web`` extra)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .limits import MAX_GOALS, SHUTDOWN_GRACE

DEFAULT_STORE = "teachable.db"
#: The environment variable that may hold ``--token``.
TOKEN_VARIABLE = "TEACHABLE_TOKEN"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "serve", help="teach the 2-D drawing skill in the browser (a local web page over a store)",
        description="Serve the teaching page and its JSON API (/api/, schema at /openapi.json) "
                    "over a skill store. A store that does not exist is an error unless --create "
                    "asks for a new one (with the skill of the 2-D experiments), so that a "
                    "store moved or deleted is never silently replaced by an empty one. Needs: "
                    "pip install 'teachable[web]'.")
    parser.add_argument("--store", type=Path, default=Path(DEFAULT_STORE),
                        help=f"the skill store (default: ./{DEFAULT_STORE})")
    parser.add_argument("--create", action="store_true",
                        help="create the store if it does not exist (a new, empty one)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to bind (default 127.0.0.1: this machine only; any other "
                             "needs --token)")
    parser.add_argument("--port", type=_integer("port", 0, 65535), default=8000,
                        help="port (default 8000; 0: a free one, printed)")
    parser.add_argument("--goals", type=_integer("goal count", 1, MAX_GOALS), default=10,
                        help=f"goals drawn reproducibly in the goal region (1 to {MAX_GOALS}, "
                             f"default 10); a store whose goals were edited on the page keeps "
                             f"its own")
    parser.add_argument("--seed", type=_integer("seed", 0, 2**63 - 1), default=0,
                        help="seed of the goals (>= 0, default 0)")
    parser.add_argument("--token", default=os.environ.get(TOKEN_VARIABLE),
                        help=f"a secret of 8 or more characters that every request must carry "
                             f"(default: ${TOKEN_VARIABLE}); required to bind anything but "
                             f"loopback")
    parser.set_defaults(func=run)


def _integer(what: str, low: int, high: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {what} (an integer), got "
                                             f"{text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected a {what} in [{low}, {high}], got "
                                             f"{value}")
        return value

    return parse


def run(args) -> int:
    try:
        import uvicorn

        from .app import create_app
    except ImportError as error:
        raise ImportError(f"teachable serve needs FastAPI and uvicorn ({error}): "
                          f"pip install 'teachable[web]'") from None
    from ..store import StoreError
    from .protocol import ACCEPT_BATCH, GuardedH11Protocol, connection_limit
    from .security import HostPolicy, login_link, resolve_binding

    binding = resolve_binding(args.host)
    _check_exposure(args, binding)
    if not _check_store_access(args.store) and not args.create:
        raise ValueError(f"--store {args.store}: no store there. Pass --create to start a new, "
                         f"empty one; if it existed, it was moved or deleted, and nothing was "
                         f"created in its place")
    # Bind before the store is opened or created: a port in use leaves nothing behind.
    try:
        sock = binding.listen(args.port)
    except OSError as error:
        raise ValueError(f"--host/--port: cannot listen on {binding.url(args.port)}: "
                         f"{error.strerror or error}") from None
    try:
        app = create_app(args.store, n_goals=args.goals, seed=args.seed,
                         allowed_hosts=HostPolicy.for_binding(binding), token=args.token)
    except BaseException as error:
        sock.close()
        if isinstance(error, StoreError):
            raise ValueError(str(error)) from None
        if isinstance(error, PermissionError):
            raise ValueError(f"--store {args.store}: permission denied "
                             f"({error.strerror or error})") from None
        raise
    url = binding.url(sock.getsockname()[1])
    opened = login_link(url, args.token) if args.token else url
    print(f"teachable: serving {args.store} at {url} (open {opened}; Ctrl+C stops)", flush=True)
    GuardedH11Protocol.limit = connection_limit()
    config = uvicorn.Config(app, log_level="warning", timeout_graceful_shutdown=SHUTDOWN_GRACE,
                            http=GuardedH11Protocol, ws="none", backlog=ACCEPT_BATCH)
    uvicorn.Server(config).run(sockets=[sock])
    return 0


def _check_store_access(store: Path) -> bool:
    """Whether ``store`` exists; a store this user cannot reach or cannot write is refused
    here, before anything is opened (SQLite would open a read-only file read-only, and the
    first demonstration would fail).

    Raises
    ------
    ValueError
        Naming ``--store``, if its folder cannot be searched, or the file or its folder (where
        SQLite keeps its journal) cannot be written by this user.
    """
    folder = store.parent if str(store.parent) else Path(".")
    try:
        store.stat()
    except FileNotFoundError:
        return False
    except PermissionError:
        raise ValueError(f"--store {store}: permission denied: this user cannot search the "
                         f"folder {folder} to reach the store") from None
    except OSError as error:
        raise ValueError(f"--store {store}: cannot reach it ({error.strerror or error})") from None
    for path, what in ((store, "the file"), (folder, "its folder (for SQLite's journal)")):
        if not os.access(path, os.W_OK, effective_ids=os.access in os.supports_effective_ids):
            raise ValueError(f"--store {store}: permission denied: this user cannot write "
                             f"{what}, so nothing taught on the page could be recorded; make "
                             f"it writable, or serve a copy (teachable export or cp)")
    return True


def _check_exposure(args, binding) -> None:
    """Refuse a non-loopback address without a token; warn with one."""
    if args.token is not None and len(args.token) < 8:
        raise ValueError(f"--token: expected at least 8 characters, got {len(args.token)}")
    if binding.loopback:
        return
    where = "every interface" if binding.wildcard else f"{binding.address}"
    if args.token is None:
        raise ValueError(f"--host {args.host} ({where}) is not a loopback address, so anyone who "
                         f"can reach this machine could read and write the store; pass --token "
                         f"SECRET (or set {TOKEN_VARIABLE}) to require it on every request, or "
                         f"bind 127.0.0.1")
    print(f"teachable serve: warning: listening on {where} ({args.host}): every request needs "
          f"the token; the traffic is not encrypted", file=sys.stderr, flush=True)
