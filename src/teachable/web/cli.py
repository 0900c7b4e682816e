"""``teachable serve``: the teaching page in the browser (needs the ``web`` extra)."""

from __future__ import annotations

import argparse
from pathlib import Path

DEFAULT_STORE = "teachable.db"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "serve", help="teach the 2-D drawing skill in the browser (a local web page over a store)",
        description="Serve the teaching page and its JSON API (/api/, schema at /openapi.json) "
                    "over a skill store. The store is created with the skill of the 2-D "
                    "experiments if it does not exist. Needs: pip install 'teachable[web]'.")
    parser.add_argument("--store", type=Path, default=Path(DEFAULT_STORE),
                        help=f"the skill store (default: ./{DEFAULT_STORE}, created if missing)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to bind (default 127.0.0.1: this machine only)")
    parser.add_argument("--port", type=_port, default=8000, help="port (default 8000)")
    parser.add_argument("--goals", type=int, default=10,
                        help="goals drawn reproducibly in the goal region (default 10); a "
                             "store whose goals were edited on the page keeps its own")
    parser.add_argument("--seed", type=int, default=0, help="seed of the goals (default 0)")
    parser.set_defaults(func=run)


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port in [0, 65535], got {port}")
    return port


def run(args) -> int:
    try:
        import uvicorn

        from .app import create_app
    except ImportError as error:
        raise ImportError(f"teachable serve needs FastAPI and uvicorn ({error}): "
                          f"pip install 'teachable[web]'") from None
    from ..store import StoreError

    if args.goals < 1:
        raise ValueError(f"Expected --goals >= 1, got {args.goals}")
    # On a loopback address, answer only to loopback host names: a web page whose domain
    # resolves to 127.0.0.1 (DNS rebinding) is refused.
    loopback = args.host in ("127.0.0.1", "localhost", "::1")
    hosts = ["127.0.0.1", "localhost", "[::1]", "::1"] if loopback else None
    try:
        app = create_app(args.store, n_goals=args.goals, seed=args.seed, allowed_hosts=hosts)
    except StoreError as error:
        raise ValueError(str(error)) from None
    print(f"teachable: serving {args.store} at http://{args.host}:{args.port}/ (Ctrl+C stops)",
          flush=True)
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning")
    return 0
