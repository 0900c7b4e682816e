"""``GET /api/state`` of the teaching page as the store grows: O(K m) per call, not O(K m^2).

The page keeps one live teaching session per store, whose candidate set (the page's K goals)
follows the skill: after a new item its solves ``V = L^-1 K(C, X*)`` gain one row, O(K m). A page
that built a fresh session per request solved ``V`` again every time, O(K m^2), three times per
``GET /api/state``.

For each m (default 250, 500, 1000 items, uniform contexts in the goal region, the default
drawing skill) and K goals (default 10,000, uniform in the goal region), on the real app through
FastAPI's test client:

* ``first``: the first ``GET /api/state`` (builds the session: the one O(K m^2) solve);
* ``after_item``: ``POST /api/demonstrations`` of one new item, then ``GET /api/state`` (timed:
  the GET), ``--repeats`` times: the candidate set gains one row per item;
* ``same``: ``GET /api/state`` again with nothing changed;
* ``state_only``: ``TeachingPage.state()`` after a new item recorded into the store directly,
  without HTTP, JSON or the response model (the part that scales with K m);
* ``fresh_solve``: ``skill.candidate_set(goals)`` on the same skill, what each throw-away session
  cost (O(K m^2)).

The medians go to ``results.json`` and ``results.md`` under ``--out``; the ratios between
successive m say the slope (2x items: about 2x time for O(K m), 4x for O(K m^2)). Not a test:
nothing here runs in the suite.

    nice python benchmarks/bench_web_state.py --out benchmarks/measurements/web_state
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from _results import publish

with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=".*httpx2")
    from fastapi.testclient import TestClient

from teachable.store import SkillStore
from teachable.web.app import create_app
from teachable.web.defaults import default_skill_config
from teachable.worlds.drawing import DrawingTeacher, DrawingWorkspace

SCRIPT = {"X-Teachable": "1"}


def fill_store(path: Path, m: int, seed: int) -> None:
    """A store of ``m`` human demonstrations at uniform contexts of the goal region."""
    rng = np.random.default_rng([seed, m])
    contexts = DrawingWorkspace().random_goals(m, rng)
    teacher = DrawingTeacher(imperfection=0.01, random_state=rng)
    items = [(c, teacher.demonstrate(c), None) for c in contexts]
    with SkillStore.create(path, default_skill_config()) as store:
        store.record_demonstrations(items)


def timed(call) -> tuple[float, object]:
    start = time.perf_counter()
    value = call()
    return time.perf_counter() - start, value


def measure(m: int, K: int, repeats: int, seed: int) -> dict:
    """The timings of one m (see the module notes), in seconds."""
    rng = np.random.default_rng([seed, 1, m])
    goals = np.round(DrawingWorkspace().random_goals(K, rng), 4)
    teacher = DrawingTeacher(imperfection=0.01, random_state=rng)
    with tempfile.TemporaryDirectory(prefix="bench-web-state-") as folder:
        path = Path(folder) / "bench.db"
        fill_store(path, m, seed)
        app = create_app(path, goals=goals, max_goals=K)
        page = app.state.page
        with TestClient(app, headers=SCRIPT) as client:
            first, answer = timed(lambda: client.get("/api/state"))
            assert answer.status_code == 200, answer.text
            after_item, same, state_only = [], [], []
            for _ in range(repeats):
                context = DrawingWorkspace().random_goals(1, rng)[0]
                body = {"context": context.tolist(),
                        "trajectory": teacher.demonstrate(context).tolist()}
                assert client.post("/api/demonstrations", json=body).status_code == 201
                seconds, answer = timed(lambda: client.get("/api/state"))
                assert answer.status_code == 200 and len(answer.json()["goals"]) == K
                after_item.append(seconds)
                same.append(timed(lambda: client.get("/api/state"))[0])
            for _ in range(repeats):
                context = DrawingWorkspace().random_goals(1, rng)[0]
                with page.lock:
                    page.store.record_demonstration(context, teacher.demonstrate(context))
                state_only.append(timed(page.state)[0])
            builds = page.live.n_builds
            skill = page.store.skill
            fresh = [timed(lambda: skill.candidate_set(goals))[0] for _ in range(2)]
    return {"m": m, "K": K, "first": first, "after_item": statistics.median(after_item),
            "same": statistics.median(same), "state_only": statistics.median(state_only),
            "fresh_solve": statistics.median(fresh), "session_builds": builds,
            "repeats": repeats}


def report(rows: list[dict]) -> list[str]:
    keys = ["first", "after_item", "same", "state_only", "fresh_solve"]
    lines = ["| m | K | " + " | ".join(f"{k} (s)" for k in keys) + " | session builds |",
             "|---|---|" + "---|" * len(keys) + "---|"]
    for row in rows:
        lines.append(f"| {row['m']} | {row['K']} | "
                     + " | ".join(f"{row[k]:.3f}" for k in keys)
                     + f" | {row['session_builds']} |")
    lines += ["", "Ratio of each median to the previous m's (2x items: 2 for O(K m), 4 for "
              "O(K m^2)):", "", "| m | " + " | ".join(keys) + " |",
              "|---|" + "---|" * len(keys)]
    for before, row in zip(rows, rows[1:], strict=False):
        lines.append(f"| {before['m']} -> {row['m']} | "
                     + " | ".join(f"{row[k] / before[k]:.2f}" for k in keys) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m", type=int, nargs="+", default=[250, 500, 1000])
    parser.add_argument("--K", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    for m in args.m:
        rows.append(measure(m, args.K, args.repeats, args.seed))
        print(json.dumps(rows[-1]), flush=True)
    machine = {"platform": platform.platform(), "processor": platform.processor(),
               "cpus": os.cpu_count(), "load_average": os.getloadavg()}
    settings = vars(args) | {"out": None if args.out is None else str(args.out)}
    publish({"rows": rows, "machine": machine, "settings": settings}, report(rows), args.out)


if __name__ == "__main__":
    main()
