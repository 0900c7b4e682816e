"""Import then export of ROS 2 bags: 10 demonstrations of a 7-joint arm, one rosbag2 (MCAP) per
demonstration, 5 s each at about 100 Hz (500 JointState messages of 8 joints: the arm's 7 and a
gripper), written by ``rosbags`` (the test suite's writer, ``tests/robot_io/robot_bags.py``).

After one untimed in-process run of each command (its imports), timed in round-robin rounds
(the machine is shared, its speed drifts):

- ``import``: ``teachable import BAG... --store S --topic /joint_states --joints j1..j7
  --context end`` in process (``teachable.cli.main``), the default calibrated model, its
  hyperparameter fit included (``--restarts 0``), into a new store each time;
- ``import --no-fit``: the same with ``--model thesis --no-fit`` (reading, checking, recording);
- ``export``: ``teachable export --format ros2-bag --out plan.mcap --max-velocity 1
  --max-acceleration 2 --max-jerk 20 --current 0,...`` in process (predict, learned duration,
  time parameterization, ruckig, the MCAP writer);
- the same two commands as fresh ``teachable`` processes (``subprocess``), start-up included:
  the target is under 2 s each, as a user runs them;
- the start-up alone: ``python -c "import teachable"`` and ``teachable --help`` as processes.

Each step's wall-clock time and CPU time (user + system: what it costs whatever the load of the
shared machine) are kept; the medians, every round, the target's verdict and the machine's load
go to ``results.json`` and ``results.md`` under ``--out`` (through ``_results.publish``).

Run:  python benchmarks/bench_robot_io.py --out benchmarks/measurements/robot_io
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "robot_io"))    # robot_bags: the bag writer

from _results import publish  # noqa: E402
from robot_bags import ARM_JOINTS, recording, write_rosbag2  # noqa: E402

from teachable.cli import main  # noqa: E402

N_DEMOS = 10
N_SAMPLES = 500
#: The target: each of ``import`` and ``export``, as a process, under this many seconds.
TARGET_S = 2.0
#: The start-up alone, as processes (no command).
STARTUP = {"python -c 'import teachable'": [sys.executable, "-c", "import teachable"],
           "teachable --help": [str(Path(sys.executable).parent / "teachable"), "--help"]}


def write_bags(folder: Path) -> list[str]:
    return [str(write_rosbag2(folder / f"demo_{i:02d}", [recording(i, N_SAMPLES)]))
            for i in range(N_DEMOS)]


def commands(folder: Path, bags: list[str], tag: str) -> dict[str, list[str]]:
    joints = ",".join(ARM_JOINTS)
    store = folder / f"arm-{tag}.db"
    thesis = folder / f"arm-{tag}-thesis.db"
    context = [f"{v:.6f}" for v in recording(3, N_SAMPLES).joints[-1]]
    base = ["--topic", "/joint_states", "--joints", joints, "--context", "end"]
    return {
        "import": ["import", *bags, "--store", str(store), *base, "--restarts", "0"],
        "import --no-fit": ["import", *bags, "--store", str(thesis), *base, "--model",
                            "thesis", "--no-fit"],
        "export": ["export", "--store", str(store), "--context", *context, "--format",
                   "ros2-bag", "--out", str(folder / f"plan-{tag}.mcap"), "--max-velocity",
                   "1", "--max-acceleration", "2", "--max-jerk", "20", "--current",
                   ",".join(["0"] * 7)],
    }


def timed_in_process(arguments: list[str]) -> tuple[float, float]:
    """Wall-clock and CPU seconds of ``teachable ARGUMENTS`` run in this process."""
    start, cpu = time.perf_counter(), time.process_time()
    with open(os.devnull, "w") as quiet:
        stdout, stderr = sys.stdout, sys.stderr
        sys.stdout = sys.stderr = quiet
        try:
            status = main(arguments)
        finally:
            sys.stdout, sys.stderr = stdout, stderr
    elapsed = time.perf_counter() - start, time.process_time() - cpu
    if status != 0:
        raise SystemExit(f"teachable {' '.join(arguments[:1])} failed with status {status}")
    return elapsed


def timed_process(arguments: list[str]) -> tuple[float, float]:
    """Wall-clock and CPU seconds of a fresh ``teachable`` process running ``arguments``."""
    return timed_command([str(Path(sys.executable).parent / "teachable"), *arguments])


def timed_command(command: list[str]) -> tuple[float, float]:
    """Wall-clock and CPU seconds (user + system, of the child) of ``command``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def run(rounds: int) -> dict:
    folder = Path(tempfile.mkdtemp(prefix="bench-robot-io-"))
    load = os.getloadavg()
    try:
        start = time.perf_counter()
        bags = write_bags(folder)
        writing = time.perf_counter() - start
        size = sum(f.stat().st_size for bag in bags for f in Path(bag).iterdir())
        for arguments in commands(folder, bags, "warm-up").values():
            timed_in_process(arguments)     # untimed: the imports the commands need, once
        times: dict[str, list[float]] = {}
        cpu: dict[str, list[float]] = {}

        def keep(name: str, measured: tuple[float, float]) -> None:
            times.setdefault(name, []).append(measured[0])
            cpu.setdefault(name, []).append(measured[1])

        for index in range(rounds):
            for how, timer in (("in process", timed_in_process), ("process", timed_process)):
                for name, arguments in commands(folder, bags, f"{how[0]}{index}").items():
                    if how == "process" and name == "import --no-fit":
                        continue
                    keep(f"{name} ({how})", timer(arguments))
            for name, command in STARTUP.items():
                keep(f"{name} (process)", timed_command(command))
        medians = {name: statistics.median(v) for name, v in times.items()}
        target = {name: medians[f"{name} (process)"] < TARGET_S for name in ("import", "export")}
        return {"n_demonstrations": N_DEMOS, "samples_per_demonstration": N_SAMPLES,
                "joints": len(ARM_JOINTS), "bag_bytes": size, "writing_bags_s": writing,
                "rounds": rounds, "times_s": times, "median_s": medians, "cpu_s": cpu,
                "median_cpu_s": {name: statistics.median(v) for name, v in cpu.items()},
                "target_s": TARGET_S,
                "target_met": target,
                "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                            "platform": platform.platform(), "load_average_start": load,
                            "load_average_end": os.getloadavg()}}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def report(results: dict) -> list[str]:
    lines = [f"# Import and export of ROS 2 bags ({results['n_demonstrations']} demonstrations, "
             f"{results['joints']} joints, {results['samples_per_demonstration']} samples each)",
             "", "| step | median (s) | CPU, median (s) | all rounds (s) |", "|---|---|---|---|"]
    for name, values in results["times_s"].items():
        lines.append(f"| {name} | {results['median_s'][name]:.3f} | "
                     f"{results['median_cpu_s'][name]:.3f} | "
                     f"{', '.join(f'{v:.3f}' for v in values)} |")
    verdict = ", ".join(f"{name} {results['median_s'][f'{name} (process)']:.2f} s "
                        f"({'met' if met else 'not met'})"
                        for name, met in results["target_met"].items())
    machine = results["machine"]
    lines += ["", f"Target, as processes: under {results['target_s']:g} s each (wall clock): "
              f"{verdict}. CPU is user + system time of the command (of its process, or of this "
              f"one in process): what it costs whatever the load of the shared machine.", "",
              f"Python {machine['python']}, {machine['cpus']} cores, {machine['platform']}; "
              f"load average at the start {_load(machine['load_average_start'])}, at the end "
              f"{_load(machine['load_average_end'])} (1, 5, 15 minutes)."]
    return lines


def _load(averages) -> str:
    return ", ".join(f"{value:.1f}" for value in averages)


def main_cli() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="folder for results.json/.md")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    results = run(args.rounds)
    publish(results, report(results), args.out)


if __name__ == "__main__":
    main_cli()
