"""Amplification loads on ``teachable serve``: does the teacher's page stay fast while other
clients make the server work?

Two scenarios, each against ``teachable serve`` on 127.0.0.1 (a free port):

* ``flood`` (issue 12.3): the latency of a probe (``GET /api/state``) idle, then while three
  clients send 1 MiB bodies of 90,000 unknown keys back to back, then idle again. Before the
  fix one such body got a 7.9 MB answer in 1.4 s and three clients raised the probe from 14 ms
  to 2.1 s.
* ``cross-site``: a store of 150 items x 5,000 samples; the teacher's demonstrations
  (``POST /api/demonstrations``, one every 0.1 s) idle, then under six loops a web site in the
  same browser can run with ``<img>`` tags (three ``GET /api/store``, three ``GET /api/heatmap``
  alternating n = 99 and 100), first as a browser marks them (``Sec-Fetch-Site: cross-site``,
  ``Sec-Fetch-Mode: no-cors``: refused at once), then unmarked, as an older browser or a script
  sends them (answered from the page's caches, recomputed once per new item), then idle again.
  A server that answers such loops in full (no cross-site guard, no caches) makes the
  demonstrations wait about 20x the idle median on the 2-core machine.

The target of both: the loaded median within 2x of the idle one (for the cross-site loops:
marked ones; the unmarked ones are reported), no demonstration refused, no 5xx. Not a test:
nothing here runs in the suite.

    nice python benchmarks/bench_web_amplification.py --scenario flood \
        --out benchmarks/measurements/web_amplification
    nice python benchmarks/bench_web_amplification.py --scenario cross-site \
        --out benchmarks/measurements/web_amplification
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
from _results import publish

BODY_BYTES = 1 << 20
N_KEYS = 90_000
SCRIPT = {"X-Teachable": "1"}


def flood_body() -> bytes:
    """90,000 unknown keys, padded with spaces to exactly 1 MiB (the server's body limit)."""
    body = json.dumps({str(k): 0 for k in range(N_KEYS)}, separators=(",", ":")).encode()
    assert len(body) <= BODY_BYTES, len(body)
    return body + b" " * (BODY_BYTES - len(body))


def start_server(folder: Path) -> tuple[subprocess.Popen, str]:
    process = subprocess.Popen(
        [sys.executable, "-m", "teachable", "serve", "--store", str(folder / "bench.db"),
         "--create", "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    line = process.stdout.readline()
    if " at http" not in line:
        process.kill()
        raise SystemExit(f"teachable serve did not start: {line}{process.stdout.read()}")
    url = line.split(" at ", 1)[1].split()[0].rstrip("/")
    deadline = time.monotonic() + 30
    while True:
        try:
            httpx.get(f"{url}/api/state", timeout=2)
            return process, url
        except httpx.TransportError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def probe(client: httpx.Client, n: int, pause: float) -> list[float]:
    """``n`` probe latencies (s), one every ``pause`` seconds."""
    times = []
    for _ in range(n):
        start = time.perf_counter()
        response = client.get("/api/state")
        times.append(time.perf_counter() - start)
        if response.status_code != 200:
            raise SystemExit(f"probe answered {response.status_code}: {response.text[:200]}")
        time.sleep(pause)
    return times


def attack(url: str, body: bytes, stop: threading.Event, tally: dict, lock: threading.Lock):
    """Send the flood body back to back until ``stop``; count requests, statuses and bytes."""
    headers = {**SCRIPT, "Content-Type": "application/json"}
    with httpx.Client(base_url=url, timeout=60) as client:
        while not stop.is_set():
            response = client.post("/api/demonstrations", content=body, headers=headers)
            with lock:
                tally["requests"] += 1
                tally["sent"] += len(body)
                tally["received"] += len(response.content)
                tally["statuses"][response.status_code] = (
                    tally["statuses"].get(response.status_code, 0) + 1)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", choices=["flood", "cross-site"], default="flood")
    parser.add_argument("--probes", type=int, default=40,
                        help="probes (flood) or demonstrations (cross-site) per phase")
    parser.add_argument("--attackers", type=int, default=3, help="flood clients")
    parser.add_argument("--items", type=int, default=150, help="cross-site: items in the store")
    parser.add_argument("--samples", type=int, default=5000,
                        help="cross-site: samples per item")
    parser.add_argument("--out", type=Path, help="folder for the results (.json and .md)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="teachable-bench-") as folder:
        if args.scenario == "cross-site":
            from bench_web_cross_site import build_store, measure_cross_site, report_cross_site

            build_store(Path(folder) / "bench.db", args.items, args.samples)
        process, url = start_server(Path(folder))
        try:
            result = (measure_cross_site(url, args) if args.scenario == "cross-site"
                      else measure(url, flood_body(), args))
        finally:
            process.terminate()
            process.wait(10)
    if args.scenario == "cross-site":
        report_cross_site(result, args.out)
        return 0 if result["passed"] else 1
    report(result, args.out)
    return 0 if result["ratio"] <= 2.0 and not result["server_errors"] else 1


def measure(url: str, body: bytes, args) -> dict:
    with httpx.Client(base_url=url, timeout=60) as client:
        probe(client, 10, 0.01)                                    # warm-up
        idle = probe(client, args.probes, 0.02)
        stop, lock = threading.Event(), threading.Lock()
        tally = {"requests": 0, "sent": 0, "received": 0, "statuses": {}}
        threads = [threading.Thread(target=attack, args=(url, body, stop, tally, lock))
                   for _ in range(args.attackers)]
        for thread in threads:
            thread.start()
        time.sleep(1.0)                                            # the load is running
        loaded = probe(client, args.probes, 0.02)
        stop.set()
        for thread in threads:
            thread.join(120)
        after = probe(client, args.probes, 0.02)
    idle_ms = 1e3 * statistics.median(idle)
    loaded_ms = 1e3 * statistics.median(loaded)
    return {
        "probe": "GET /api/state (new store, 10 goals)",
        "attack": f"{args.attackers} clients, POST /api/demonstrations, {BODY_BYTES} bytes of "
                  f"{N_KEYS} unknown keys, back to back",
        "idle_median_ms": idle_ms, "loaded_median_ms": loaded_ms,
        "after_median_ms": 1e3 * statistics.median(after),
        "loaded_p90_ms": 1e3 * statistics.quantiles(loaded, n=10)[-1],
        "ratio": loaded_ms / idle_ms, "n_probes": args.probes,
        "attack_requests": tally["requests"], "attack_bytes_sent": tally["sent"],
        "attack_bytes_received": tally["received"],
        "attack_statuses": {str(k): v for k, v in tally["statuses"].items()},
        "server_errors": sum(v for k, v in tally["statuses"].items() if k >= 500),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.platform()}",
        "python": platform.python_version(),
    }


def report(result: dict, out: Path | None) -> None:
    lines = [
        "# The amplification probe (issue 12.3)", "",
        f"Probe: {result['probe']}; load: {result['attack']}.", "",
        "| phase | median probe latency (ms) |", "|---|---|",
        f"| idle | {result['idle_median_ms']:.1f} |",
        f"| under load | {result['loaded_median_ms']:.1f} (p90 {result['loaded_p90_ms']:.1f}) |",
        f"| idle again | {result['after_median_ms']:.1f} |", "",
        f"Ratio loaded / idle: **{result['ratio']:.2f}** (target <= 2). The attackers sent "
        f"{result['attack_requests']} requests, {result['attack_bytes_sent'] / 1e6:.1f} MB, and "
        f"received {result['attack_bytes_received'] / 1e3:.1f} kB; statuses "
        f"{result['attack_statuses']}.", "",
        f"Machine: {result['machine']}, Python {result['python']}.",
    ]
    publish(result, lines, out)


if __name__ == "__main__":
    sys.exit(main())
