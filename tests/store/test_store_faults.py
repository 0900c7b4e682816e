"""A full disk and a killed copy, against real processes: what a store acknowledges is what it
holds, and a store file that appears is complete.

- A ``teachable serve`` process whose files may not grow past a limit (``RLIMIT_FSIZE``, the
  way to simulate a full disk): every demonstration answered 201 is in the store after a
  restart, every one answered with an error is not, and once the limit is lifted the next one
  is recorded by the same process.
- ``teachable store-fit`` killed (SIGKILL) at several moments: ``--out`` is then missing or
  the complete copy, never a valid store with part of the log, and running it again works.
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from conftest import smooth_trajectory, stop_process

from teachable import Skill
from teachable.store import SkillStore

SCRIPT = {"X-Teachable": "1"}


def _limit_file_size(limit: int):
    """A ``preexec_fn``: files of the child may not grow past ``limit`` bytes (the hard limit
    stays unlimited, so that the test can lift it later)."""
    def limit_in_child() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))
    return limit_in_child


def _serve(store: Path, preexec_fn=None) -> tuple[subprocess.Popen, str, list[str]]:
    process = subprocess.Popen(
        [sys.executable, "-m", "teachable", "serve", "--store", str(store), "--port", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, preexec_fn=preexec_fn,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    output: list[str] = []
    threading.Thread(target=lambda: output.extend(process.stdout), daemon=True).start()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        urls = [line.split(" at ", 1)[1].split()[0].rstrip("/") for line in list(output)
                if " at http" in line]
        if urls:
            return process, urls[0], output
        if process.poll() is not None:
            break
        time.sleep(0.05)
    stop_process(process)
    raise AssertionError(f"serve printed no URL: {output}")


def _long_demo(k: int, n_samples: int = 4000) -> dict:
    goal = [2.0 + 0.5 * (k % 12), 1.0 + 0.7 * (k // 12)]
    return {"context": goal, "trajectory": smooth_trajectory(goal, n_samples).tolist()}


def _store_with_one_item(path: Path) -> None:
    with SkillStore.create(path, Skill(n_basis=5, n_steps=50).get_config()) as store:
        store.record_demonstration([0.5, 0.5], smooth_trajectory([0.5, 0.5], 50))


@pytest.mark.parametrize("headroom", [300_000, 700_000])
@pytest.mark.slow
def test_a_full_disk_acknowledges_exactly_what_is_stored(tmp_path, headroom):
    path = tmp_path / "full.db"
    _store_with_one_item(path)
    limit = path.stat().st_size + headroom
    process, url, output = _serve(path, _limit_file_size(limit))
    acknowledged, refused = [], []
    try:
        with httpx.Client(base_url=url, headers=SCRIPT, timeout=60) as client:
            for k in range(30):
                answer = client.post("/api/demonstrations", json=_long_demo(k))
                assert answer.status_code in (201, 409), answer.text[:300]
                (acknowledged if answer.status_code == 201 else refused).append(k)
            assert refused, f"the limit of {limit} bytes refused nothing"
            assert acknowledged, "the limit refused everything"
            # Lift the limit of the running server: the next demonstration is recorded.
            resource.prlimit(process.pid, resource.RLIMIT_FSIZE,
                             (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
            after = client.post("/api/demonstrations", json=_long_demo(30))
            assert after.status_code == 201, after.text[:300]
            acknowledged.append(30)
    finally:
        stop_process(process)
    with SkillStore.open(path) as store:
        held = [item.context.tolist() for item in store.items(active_only=False)][1:]
    assert held == [_long_demo(k)["context"] for k in acknowledged], (
        f"acknowledged {acknowledged}, refused {refused}, held {held}; {''.join(output)[-2000:]}")


def _store_of(path: Path, n_items: int) -> list:
    """A store of ``n_items`` (one transaction), with an undo and goals; its events."""
    items = [([0.01 * i, np.sin(i)], smooth_trajectory([0.01 * i, 1.0], 30 + i % 9), None)
             for i in range(n_items)]
    with SkillStore.create(path, Skill(n_basis=5, n_steps=30).get_config()) as store:
        store.record_demonstrations(items)
        store.undo()
        store.add_goals([[0.1, 0.2]])
        return _events(store)


def _events(store: SkillStore) -> list:
    return [(e.id, e.kind, e.created) for e in store.history()]


def _store_fit(store: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "teachable", "store-fit", "--store",
                             str(store), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _kill_after_partial(source: Path, out: Path, delay: float) -> None:
    """Run ``store-fit`` into ``out`` and SIGKILL it ``delay`` s after its temporary file
    appeared (the replay is running then), or when it ends by itself."""
    process = _store_fit(source, out)
    deadline = time.monotonic() + 300
    while process.poll() is None and time.monotonic() < deadline:
        if list(out.parent.glob(f".{out.name}.*.partial")) or out.exists():
            time.sleep(delay)
            break
        time.sleep(0.002)
    process.send_signal(signal.SIGKILL)
    process.wait(60)


@pytest.mark.slow
def test_a_killed_store_fit_leaves_no_store_or_the_complete_copy(tmp_path):
    source = tmp_path / "taught.db"
    events = _store_of(source, 100)
    outcomes = {}
    for delay in (0.0, 0.1, 0.4, 1.0, 3.0):
        out = tmp_path / f"fitted-{delay}.db"
        _kill_after_partial(source, out, delay)
        if out.exists():
            with SkillStore.open(out) as fitted:       # never a store with part of the log
                assert _events(fitted) == events and len(fitted.goals()) == 1
            outcomes[delay] = "complete"
        else:
            outcomes[delay] = "none"
    assert outcomes[0.0] == "none", outcomes           # killed inside the replay
    out = tmp_path / "fitted-0.0.db"
    rerun = _store_fit(source, out)                     # running it again works
    assert rerun.wait(300) == 0, rerun.stderr.read()
    with SkillStore.open(out) as fitted:
        assert _events(fitted) == events
    leftovers = sorted(p.name for p in tmp_path.iterdir() if ".partial" in p.name)
    assert all(name.startswith(".fitted-") for name in leftovers), leftovers


@pytest.mark.slow
def test_an_import_onto_a_full_disk_records_nothing(tmp_path):
    from teachable.io import RawDemonstration, save_demonstrations_npz

    demos = [RawDemonstration(smooth_trajectory([0.1 * k, 1.0], 4000), np.array([0.1 * k]),
                              label=f"d{k}") for k in range(20)]
    source = save_demonstrations_npz(demos, tmp_path / "many.npz")
    existing = tmp_path / "existing.db"
    with SkillStore.create(existing, Skill(n_basis=5, n_steps=50).get_config()) as store:
        store.record_demonstration([5.0], smooth_trajectory([5.0, 1.0], 50))
    for store_path, extra in ((tmp_path / "new.db", ["--model", "thesis", "--no-fit"]),
                              (existing, [])):
        limit = (store_path.stat().st_size if store_path.exists() else 0) + 300_000
        result = subprocess.run(
            [sys.executable, "-m", "teachable", "import", str(source), "--store",
             str(store_path), *extra], capture_output=True, text=True, timeout=300,
            preexec_fn=_limit_file_size(limit))
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 1 and len(lines) == 1, result.stderr
        assert "error: " in lines[0] and "disk I/O error" in lines[0], result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing.db", "many.npz"]
    with SkillStore.open(existing) as store:
        assert len(store.history()) == 1


@pytest.mark.slow
def test_a_killed_import_into_a_new_store_leaves_no_store(tmp_path):
    from teachable.io import RawDemonstration, save_demonstrations_npz

    demos = [RawDemonstration(smooth_trajectory([0.01 * k, 1.0], 2000), np.array([0.01 * k]),
                              label=f"d{k}") for k in range(150)]
    source = save_demonstrations_npz(demos, tmp_path / "many.npz")
    store = tmp_path / "new.db"
    command = [sys.executable, "-m", "teachable", "import", str(source), "--store", str(store),
               "--model", "thesis", "--no-fit"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while process.poll() is None and time.monotonic() < deadline:
        if list(tmp_path.glob(".new.db.*.partial")):      # recording has begun
            break
        time.sleep(0.002)
    process.send_signal(signal.SIGKILL)
    process.wait(60)
    assert not store.exists()
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    with SkillStore.open(store) as opened:
        assert len(opened) == 150
