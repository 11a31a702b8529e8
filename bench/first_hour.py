"""The first hour of a new user: CPU and wall seconds of ``fdi check`` and ``fdi design`` on every bundled benchmark.

Each command runs as its own process, as a user types it (interpreter start, imports, spec loading included).
CPU seconds are user + system of the child (``resource.getrusage(RUSAGE_CHILDREN)``): on a shared machine they
move much less than wall seconds. Baselines measured in the same run:

* ``fdi --help`` — the interpreter start and the CLI module, the floor of every command;
* the same design through the Python API without a report (``fdi_cli.design(SPEC)``: check, design, threshold and
  Monte Carlo, no figures, no Markdown/HTML) — the report's share is design / no-report;
* ``fdi design`` held to one core (``taskset -c 0``, where available): the report's figures are then drawn one
  after the other instead of on two processes (fdi_cli/report/jobs.py) — the wall seconds the second core saves,
  and the CPU seconds the second process costs.

Targets (issue #21, 2 idle cores): ``check`` ≤ 2 s wall on a benchmark, ``design`` ≤ 5 s wall with the default
runs. Each command runs REPEAT times (default 3); the smallest CPU and wall are printed, and the median wall.

    .venv/bin/python bench/first_hour.py [REPEAT] [BENCHMARK ...]

On a machine other processes keep busy, the wall seconds measure the neighbours; ``chrt -f 10 .venv/bin/python
bench/first_hour.py …`` (real-time scheduling, inherited by every command and its figure processes; needs the
privilege) gives the commands the cores as on an idle machine, for the few seconds each runs.
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ("dc_motor", "ehsa", "inverted_pendulum", "three_tank", "vehicle_lateral")


def measure(argv: list[str], repeat: int) -> tuple[float, float, float]:
    """(CPU seconds, wall seconds, median wall seconds) of one command: the smallest CPU and wall of ``repeat``
    runs each, and the median of their walls."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.setdefault("OPENBLAS_NUM_THREADS", "1")  # what the CLI sets for itself (fdi_cli/cli.py), for the API too
    cpus, walls = [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        done = subprocess.run(argv, env=env, cwd=ROOT, capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if done.returncode not in (0, 1):  # 1: a requirement not met is still a finished design
            raise SystemExit(f"{' '.join(argv)} exited {done.returncode}:\n{done.stderr}")
        cpus.append((after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
    return min(cpus), min(walls), statistics.median(walls)


def main(repeat: int = 3, names=BENCHMARKS) -> int:
    fdi = [sys.executable, "-m", "fdi_cli"]
    one_core = shutil.which("taskset") is not None and len(os.sched_getaffinity(0)) >= 2
    help_cpu, help_wall, _ = measure(fdi + ["--help"], repeat)
    print(f"baseline `fdi --help`: {help_cpu:.2f} s CPU, {help_wall:.2f} s wall (best of {repeat}); "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'benchmark':18s} {'command':28s} {'CPU s':>6s} {'wall s':>6s} {'median':>6s} {'CPU/help':>8s} "
          f"{'CPU/no-report':>13s}")
    with tempfile.TemporaryDirectory(prefix="fdi-first-hour-") as tmp:
        for name in names:
            check = measure(fdi + ["check", name], repeat)
            design = measure(fdi + ["design", name, "--out", str(Path(tmp) / name)], repeat)
            rows = [("fdi check", check), ("fdi design", design)]
            if one_core:
                rows.append(("fdi design, one core", measure(["taskset", "-c", "0"] + fdi + [
                    "design", name, "--out", str(Path(tmp) / f"{name}-1")], repeat)))
            bare = measure([sys.executable, "-c", f"import fdi_cli; fdi_cli.design({name!r})"], repeat)
            for label, (c, w, med) in rows + [("API design, no report", bare)]:
                extra = f"{c / bare[0]:13.2f}" if label.startswith("fdi design") else f"{'':13s}"
                print(f"{name:18s} {label:28s} {c:6.2f} {w:6.2f} {med:6.2f} {c / help_cpu:8.1f} {extra}")
    return 0


if __name__ == "__main__":
    args = sys.argv[1:]
    rep = int(args.pop(0)) if args and args[0].isdigit() else 3
    sys.exit(main(rep, tuple(args) or BENCHMARKS))
