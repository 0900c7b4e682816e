"""The cross-site scenario of ``bench_web_amplification.py --scenario cross-site``: the
teacher's demonstrations under six loops another web site can make the browser run.

Run it through ``bench_web_amplification.py`` (which starts the server); see its docstring.
"""

from __future__ import annotations

import os
import platform
import statistics
import threading
import time
from pathlib import Path

import httpx
import numpy as np
from _results import publish

#: What a browser sends with an ``<img src=...>`` of another site.
CROSS_SITE = {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "no-cors",
              "Sec-Fetch-Dest": "image"}
SCRIPT = {"X-Teachable": "1"}
#: The six loops: three downloads, three heat maps alternating n.
LOOPS = ["download"] * 3 + ["heatmap"] * 3


def _path(start, goal, n_samples: int, bow: float) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n_samples)[:, None]
    side = np.array([-(goal[1] - start[1]), goal[0] - start[0]])
    side /= np.linalg.norm(side)
    return start + s * (goal - start) + bow * np.sin(np.pi * s) * side


def build_store(path: Path, n_items: int, n_samples: int) -> None:
    """A page store of ``n_items`` demonstrations of ``n_samples`` samples each (goals drawn
    in the goal region, distinct)."""
    from teachable.store import SkillStore
    from teachable.web.defaults import default_skill_config

    rng = np.random.default_rng(0)
    start = np.array([5.0, 0.0])
    with SkillStore.create(path, default_skill_config()) as store:
        for _ in range(n_items):
            goal = rng.uniform([1, 4], [9, 9])
            store.record_demonstration(goal, _path(start, goal, n_samples,
                                                   rng.uniform(-0.5, 0.5)))


def teacher(client: httpx.Client, n: int, pause: float, rng) -> tuple[list[float], dict]:
    """``n`` demonstrations (200 samples, a new goal each), one every ``pause`` s: their
    latencies (s) and statuses."""
    times, statuses = [], {}
    for _ in range(n):
        goal = rng.uniform([1, 4], [9, 9])
        body = {"context": goal.tolist(),
                "trajectory": _path(np.array([5.0, 0.0]), goal, 200, 0.3).tolist()}
        start = time.perf_counter()
        response = client.post("/api/demonstrations", json=body, headers=SCRIPT)
        times.append(time.perf_counter() - start)
        statuses[response.status_code] = statuses.get(response.status_code, 0) + 1
        time.sleep(pause)
    return times, statuses


def loop(url: str, kind: str, marked: bool, stop: threading.Event, tally: dict,
         lock: threading.Lock) -> None:
    """GET the download or the heat map (n alternating 99, 100) back to back until ``stop``."""
    headers = CROSS_SITE if marked else {}
    with httpx.Client(base_url=url, timeout=60) as client:
        k = 0
        while not stop.is_set():
            path = "/api/store" if kind == "download" else f"/api/heatmap?n={99 + k % 2}"
            response = client.get(path, headers=headers)
            k += 1
            with lock:
                tally["requests"] += 1
                tally["received"] += len(response.content)
                tally["statuses"][response.status_code] = (
                    tally["statuses"].get(response.status_code, 0) + 1)


def under_loops(url: str, client: httpx.Client, args, marked: bool, rng) -> dict:
    stop, lock = threading.Event(), threading.Lock()
    tally = {"requests": 0, "received": 0, "statuses": {}}
    threads = [threading.Thread(target=loop, args=(url, kind, marked, stop, tally, lock))
               for kind in LOOPS]
    for thread in threads:
        thread.start()
    time.sleep(1.0)                                             # the loops are running
    times, statuses = teacher(client, args.probes, 0.1, rng)
    stop.set()
    for thread in threads:
        thread.join(120)
    return {"times": times, "statuses": statuses, "loops": tally}


def _phase(times: list[float], statuses: dict, loops: dict | None = None) -> dict:
    return {"median_ms": 1e3 * statistics.median(times),
            "p90_ms": 1e3 * statistics.quantiles(times, n=10)[-1],
            "demonstrations": len(times),
            "refused": sum(v for k, v in statuses.items() if k != 201),
            "statuses": {str(k): v for k, v in statuses.items()},
            **({"loop_requests": loops["requests"], "loop_bytes_received": loops["received"],
                "loop_statuses": {str(k): v for k, v in loops["statuses"].items()}}
               if loops else {})}


def measure_cross_site(url: str, args) -> dict:
    rng = np.random.default_rng(1)
    with httpx.Client(base_url=url, timeout=60) as client:
        teacher(client, 5, 0.05, rng)                               # warm-up
        idle = _phase(*teacher(client, args.probes, 0.1, rng))
        marked_run = under_loops(url, client, args, True, rng)
        unmarked_run = under_loops(url, client, args, False, rng)
        after = _phase(*teacher(client, args.probes, 0.1, rng))
    marked = _phase(marked_run["times"], marked_run["statuses"], marked_run["loops"])
    unmarked = _phase(unmarked_run["times"], unmarked_run["statuses"], unmarked_run["loops"])
    ratio = marked["median_ms"] / idle["median_ms"]
    server_errors = sum(v for phase in (marked, unmarked)
                        for k, v in phase["loop_statuses"].items() if int(k) >= 500)
    return {
        "store": f"{args.items} items x {args.samples} samples",
        "teacher": "POST /api/demonstrations, 200 samples, a new goal, one every 0.1 s",
        "loops": "3 x GET /api/store, 3 x GET /api/heatmap (n = 99, 100 alternating)",
        "idle": idle, "marked": marked, "unmarked": unmarked, "idle_again": after,
        "ratio_marked": ratio, "ratio_unmarked": unmarked["median_ms"] / idle["median_ms"],
        "server_errors": server_errors,
        "passed": ratio <= 2.0 and not marked["refused"] and not server_errors,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.platform()}",
        "python": platform.python_version(),
    }


def report_cross_site(result: dict, out: Path | None) -> None:
    rows = [("idle", "idle"), ("six loops, marked cross-site (refused)", "marked"),
            ("six loops, unmarked (cached)", "unmarked"), ("idle again", "idle_again")]
    lines = ["# Cross-site loops against the teacher's demonstrations", "",
             f"Store: {result['store']}. Teacher: {result['teacher']}. Loops: "
             f"{result['loops']}.", "",
             "| phase | median (ms) | p90 (ms) | refused | loop requests and statuses |",
             "|---|---|---|---|---|"]
    for label, key in rows:
        phase = result[key]
        loops = (f"{phase['loop_requests']}: {phase['loop_statuses']}"
                 if "loop_requests" in phase else "")
        lines.append(f"| {label} | {phase['median_ms']:.1f} | {phase['p90_ms']:.1f} | "
                     f"{phase['refused']} of {phase['demonstrations']} | {loops} |")
    lines += ["", f"Ratio marked / idle: **{result['ratio_marked']:.2f}** (target <= 2); "
                  f"unmarked / idle: {result['ratio_unmarked']:.2f}. 5xx: "
                  f"{result['server_errors']}.", "",
              f"Machine: {result['machine']}, Python {result['python']}."]
    publish(result, lines, out, stem="cross_site")
