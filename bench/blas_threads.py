"""BLAS threads of the interior-point method: the Ch. 8 reference-model design called from Python.

The design ``refmodel-polytopic`` (default options) of the seeded polytopic plant of tests/design/robust
(``random_polytopic_plant(11, n=3, nv=3)``) is run in two fresh processes, numpy imported first (its BLAS starts
with one thread per core, as for any Python caller that does not set OPENBLAS_NUM_THREADS):

* baseline: OPENBLAS_NUM_THREADS=2 (the user's choice, kept by fdi_cli.numerics.sdp.blas_limited: the
  behaviour before the solver set the threads), and
* default: no variable (set to 1 only after numpy is loaded, by the test helpers as by fdi_cli.cli), which
  sdp.blas_limited applies to the loaded libraries during each solve.

Prints CPU and wall time, γ_ref, whether the time limit was reached, and the CPU ratio (target: default ≤ 10 s CPU,
the same γ_ref).

    .venv/bin/python bench/blas_threads.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import json, sys, time
import numpy
sys.path.insert(0, "tests")
from conftest import random_polytopic_plant
from fdi_cli.design.registry import get_method
plant, _ = random_polytopic_plant(11, n=3, nv=3)
cpu, wall = time.process_time(), time.perf_counter()
checks = get_method("refmodel-polytopic").design(plant, {}).checks
print(json.dumps({"cpu": time.process_time() - cpu, "wall": time.perf_counter() - wall,
                  "gamma_ref": checks["refinement"][-1][1], "time_limit": bool(checks.get("time_limit_reached"))}))
"""


def run(threads: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                                              "MKL_NUM_THREADS")}
    if threads is not None:
        env["OPENBLAS_NUM_THREADS"] = threads
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-c", CHILD], cwd=ROOT, env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    base, new = run("2"), run(None)
    for name, r in (("baseline (2 BLAS threads)", base), ("default (1 BLAS thread)", new)):
        print(f"{name:27s} CPU {r['cpu']:7.2f} s  wall {r['wall']:6.2f} s  γ_ref {r['gamma_ref']:.10g}  "
              f"time limit reached: {r['time_limit']}")
    print(f"CPU ratio baseline/default: {base['cpu'] / new['cpu']:.1f}x; "
          f"γ_ref relative difference {abs(base['gamma_ref'] - new['gamma_ref']) / new['gamma_ref']:.1e}")
    return 0 if new["cpu"] <= 10 and not new["time_limit"] else 1


if __name__ == "__main__":
    sys.exit(main())
