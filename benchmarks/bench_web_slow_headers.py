"""Slow-header clients against ``teachable serve``: is the teacher's ``GET /api/state`` still
answered, and how fast, while 140 sockets each send a partial request and one header line every
2 s (reopening a socket as soon as the server closes it)?

Starts ``teachable serve`` on a new store on 127.0.0.1 (a free port) with the open-file limit at
128 (so 140 held sockets would exhaust it), measures the probe idle, under the slow clients and
idle again; prints and writes (``--out``) the medians, their ratio, how many probes failed and
how often the server closed a slow socket. uvicorn's own h11 protocol, which waits for headers
without end, lets such sockets exhaust the open files: the probe then times out (10 s) until
they close. The target: every probe answered, the loaded median within 2x of the idle one.
Not a test: nothing here runs in the suite.

    nice python benchmarks/bench_web_slow_headers.py --out benchmarks/measurements/web_slow_headers
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

import httpx
from _results import publish

OPEN_FILES = 128


def start_server(folder: Path) -> tuple[subprocess.Popen, str]:
    def limit():
        resource.setrlimit(resource.RLIMIT_NOFILE, (OPEN_FILES, OPEN_FILES))

    process = subprocess.Popen(
        [sys.executable, "-m", "teachable", "serve", "--store", str(folder / "slow.db"),
         "--create", "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"}, preexec_fn=limit)
    line = process.stdout.readline()
    if " at http" not in line:
        process.kill()
        raise SystemExit(f"teachable serve did not start: {line}{process.stdout.read()}")
    url = line.split(" at ", 1)[1].split()[0].rstrip("/")
    # Drain the server's output: a full pipe would stop the server, not the slow clients.
    threading.Thread(target=process.stdout.read, daemon=True).start()
    httpx.get(f"{url}/api/state", timeout=30)
    return process, url


def probe(url: str, n: int, pause: float) -> tuple[list[float], int]:
    """``n`` probes on new connections (a fresh page load): latencies (s) and failures."""
    times, failed = [], 0
    for _ in range(n):
        start = time.perf_counter()
        try:
            ok = httpx.get(f"{url}/api/state", timeout=10).status_code == 200
        except httpx.HTTPError:
            ok = False
        times.append(time.perf_counter() - start)
        failed += not ok
        time.sleep(pause)
    return times, failed


def slow_clients(port: int, count: int, stop: threading.Event, tally: dict) -> None:
    """``count`` sockets, each a partial request plus one header line every 2 s; a socket the
    server closed is counted and opened again."""
    def open_one():
        sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        sock.sendall(b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\n")
        return sock

    sockets = []
    for _ in range(count):
        try:
            sockets.append(open_one())
        except OSError:
            tally["refused"] += 1
    line = 0
    while not stop.wait(2.0):
        for k, sock in enumerate(sockets):
            try:
                sock.sendall(f"X-Slow-{line}: 1\r\n".encode())
            except OSError:
                tally["closed"] += 1
                sock.close()
                try:
                    sockets[k] = open_one()
                except OSError:
                    tally["refused"] += 1
        line += 1
    for sock in sockets:
        sock.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--probes", type=int, default=30, help="probes per phase (default 30)")
    parser.add_argument("--sockets", type=int, default=140)
    parser.add_argument("--out", type=Path, help="folder for results.json and results.md")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="teachable-bench-") as folder:
        process, url = start_server(Path(folder))
        try:
            result = measure(url, args)
        finally:
            process.terminate()
            process.wait(10)
    report(result, args.out)
    return 0 if result["ratio"] <= 2.0 and not result["loaded_failed"] else 1


def measure(url: str, args) -> dict:
    probe(url, 5, 0.05)                                             # warm-up
    idle, idle_failed = probe(url, args.probes, 0.2)
    stop, tally = threading.Event(), {"closed": 0, "refused": 0}
    attacker = threading.Thread(target=slow_clients,
                                args=(urlsplit(url).port, args.sockets, stop, tally))
    attacker.start()
    time.sleep(3.0)                                                 # every socket is open
    loaded, loaded_failed = probe(url, args.probes, 0.2)
    stop.set()
    attacker.join(60)
    after, _ = probe(url, args.probes, 0.2)
    idle_ms, loaded_ms = 1e3 * statistics.median(idle), 1e3 * statistics.median(loaded)
    return {
        "probe": "GET /api/state on a new connection (new store, 10 goals)",
        "attack": f"{args.sockets} sockets, a partial request and a header line every 2 s "
                  f"each, reopened when closed; server open-file limit {OPEN_FILES}",
        "idle_median_ms": idle_ms, "loaded_median_ms": loaded_ms,
        "loaded_p90_ms": 1e3 * statistics.quantiles(loaded, n=10)[-1],
        "after_median_ms": 1e3 * statistics.median(after), "ratio": loaded_ms / idle_ms,
        "n_probes": args.probes, "idle_failed": idle_failed, "loaded_failed": loaded_failed,
        "slow_sockets_closed_by_server": tally["closed"],
        "slow_sockets_refused": tally["refused"],
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.platform()}",
        "python": platform.python_version(),
    }


def report(result: dict, out: Path | None) -> None:
    lines = [
        "# Slow-header clients against the page", "",
        f"Probe: {result['probe']}; load: {result['attack']}.", "",
        "| phase | median probe latency (ms) | failed probes |", "|---|---|---|",
        f"| idle | {result['idle_median_ms']:.1f} | {result['idle_failed']} |",
        f"| under the slow sockets | {result['loaded_median_ms']:.1f} (p90 "
        f"{result['loaded_p90_ms']:.1f}) | {result['loaded_failed']} of {result['n_probes']} |",
        f"| idle again | {result['after_median_ms']:.1f} | |", "",
        f"Ratio loaded / idle: **{result['ratio']:.2f}** (target <= 2). The server closed a "
        f"slow socket {result['slow_sockets_closed_by_server']} times; "
        f"{result['slow_sockets_refused']} could not be opened.", "",
        f"Machine: {result['machine']}, Python {result['python']}.",
    ]
    publish(result, lines, out)


if __name__ == "__main__":
    sys.exit(main())
