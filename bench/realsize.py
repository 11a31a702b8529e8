"""Wall times of `fdi check`, the default `fdi design` and `fdi export` at realistic sizes, each beside the
cost of its building blocks measured in the same run (issue #16, item 5).

Models: the aircraft-size plant of tests/aircraft.py (series form: n = 26, 16 inputs, 6 outputs, 3 winds,
8 actuator faults) and seeded random plants with n = 20, 50, 100, 200, 25 inputs, 6 outputs, 2
disturbances, 4 actuator faults. Each command runs as a subprocess (`python -m fdi_cli … --json`, so the
times include the interpreter start, measured separately as `--help`); `design` with --runs 10.
Building blocks, in this process on the same plant: one minimal realisation (orthogonal staircase,
SLICOT AB01ND: fdi_cli.numerics.staircase.minimal_reduction of [u, d, f] → y), one pencil reduction
(SLICOT AB08ND on the system pencil of (A, E_d, C, F_d): zeros and Kronecker structure) and one H∞ norm
(fdi_cli.numerics.norms.hinf_norm of the d → y channel, A shifted to be stable). The ratio printed is
command time / (sum of the three blocks).

Targets (2 cores): check ≤ 3 s and design ≤ 5 s at the aircraft size; within 3× the building blocks at
n = 200.

The commands run with byte-compiled modules (PYTHONPYCACHEPREFIX in the temporary directory, filled by
compileall before the first timing), as an installed package does; a PYTHONDONTWRITEBYTECODE environment
would otherwise recompile some hundred modules per command. ``--root DIR`` times the commands of another
checkout (e.g. the main branch, for a before/after table); the building blocks are always this checkout's.

Run:  PYTHONPATH=. .venv/bin/python bench/realsize.py [--root DIR] [n ...]   (default: aircraft 20 50 100 200)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from fdi_cli.numerics.norms import hinf_norm  # noqa: E402
from fdi_cli.numerics.staircase import minimal_reduction  # noqa: E402
from fdi_cli.numerics.statespace import SS  # noqa: E402
from tests.aircraft import aircraft_plant  # noqa: E402
from tests.conftest import dump_spec, plant_spec_dict, random_plant  # noqa: E402

TIMEOUT = 900  # s per command


def _env(root: Path, pycache: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root), OPENBLAS_NUM_THREADS="1", PYTHONPYCACHEPREFIX=str(pycache))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(root / "fdi_cli")], env=env, capture_output=True)
    return env


def _cli(env: dict, *args) -> tuple[float, int]:
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "fdi_cli", *args], capture_output=True, env=env, timeout=TIMEOUT)
        rc = p.returncode
    except subprocess.TimeoutExpired:
        rc = -1
    return time.perf_counter() - t0, rc


def _blocks(pl) -> dict:
    from slycot import ab08nd

    out = {}
    t0 = time.perf_counter()
    minimal_reduction(pl.A, np.hstack([pl.B, pl.Ed, pl.Ef]), pl.C)
    out["minreal"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ab08nd(pl.n, pl.kd, pl.m, pl.A.copy(), pl.Ed.copy(), pl.C.copy(), pl.Fd.copy(), equil="S")
    out["pencil"] = time.perf_counter() - t0
    shift = max(float(np.max(np.linalg.eigvals(pl.A).real)) + 1.0, 0.0)
    t0 = time.perf_counter()
    hinf_norm(SS(pl.A - shift * np.eye(pl.n), pl.Ed, pl.C, pl.Fd))
    out["hinf"] = time.perf_counter() - t0
    return out


def _random(n):
    from dataclasses import replace

    rng = np.random.default_rng(2016 + n)
    pl = random_plant(rng, n=n, m=6, ku=25, kd=2, kf=4, fault_kinds=["actuator"])
    return replace(pl, faults=tuple(replace(f, target=pl.inputs[i]) for i, f in enumerate(pl.faults)))


def main(argv):
    root = ROOT
    if argv[:1] == ["--root"]:
        root, argv = Path(argv[1]).resolve(), argv[2:]
    which = argv or ["aircraft", "20", "50", "100", "200"]
    tmp_cache = tempfile.TemporaryDirectory()
    env = _env(root, Path(tmp_cache.name))
    _blocks(_random(20))  # warm-up: the first call of each block pays its library imports
    start, _ = _cli(env, "--help")
    print(f"commands of {root}; interpreter + import (fdi --help): {start:.2f} s")
    print(f"{'model':>9s} {'n':>4s} {'check':>7s} {'design':>7s} {'export':>7s} {'minreal':>8s} {'pencil':>7s} "
          f"{'hinf':>6s}  ratios check/design/export to the blocks")
    with tempfile.TemporaryDirectory() as tmp:
        for w in which:
            pl = aircraft_plant("series") if w == "aircraft" else _random(int(w))
            spec = dump_spec(plant_spec_dict(pl, f"realsize_{w}", None), Path(tmp) / f"{w}.yaml")
            b = _blocks(pl)
            tc, rc1 = _cli(env, "check", spec, "--json")
            td, rc2 = _cli(env, "design", spec, "--runs", "10", "--out", str(Path(tmp) / f"rep_{w}"), "--json")
            te, rc3 = _cli(env, "export", spec, "--json")
            s = sum(b.values())
            flags = "" if (rc1, rc2, rc3) == (0, 0, 0) else f"  exit codes {rc1}/{rc2}/{rc3}"
            print(f"{w:>9s} {pl.n:4d} {tc:7.2f} {td:7.2f} {te:7.2f} {b['minreal']:8.3f} {b['pencil']:7.3f} "
                  f"{b['hinf']:6.3f}  {tc / s:7.1f} {td / s:7.1f} {te / s:7.1f}{flags}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
