"""Wall times of `fdi check`, the default `fdi design` and `fdi export` at realistic sizes, each beside the
cost of its building blocks measured in the same run (issue #16, item 5).

Models: the aircraft-size plant of tests/aircraft.py (series form: n = 26, 16 inputs, 6 outputs, 3 winds,
8 actuator faults) and seeded random plants with n = 20, 50, 100, 200, 25 inputs, 6 outputs, 2
disturbances, 4 actuator faults. Each command runs as a subprocess (`python -m fdi_cli … --json`, so the
times include the interpreter start, measured separately as `--help`); `design` with --runs 10.
Building blocks, in this process on the same plant: one minimal realisation (orthogonal staircase,
SLICOT AB01ND: fdi_cli.numerics.staircase.minimal_reduction of [u, d, f] → y), one pencil reduction
(SLICOT AB08ND on the system pencil of (A, E_d, C, F_d): zeros and Kronecker structure) and one H∞ norm of the
d → y channel (A shifted to be stable), the cheaper of fdi_cli.numerics.norms.hinf_norm (which also verifies by a
frequency sweep) and SLICOT AB13DD called directly; both are printed. Each block is the best (least CPU) of
BLOCK_REPEATS repetitions on the same data, and this process runs with one BLAS thread like the commands: with the
default (one thread per core) OpenBLAS threads spin while they wait, and on a loaded machine that spinning is CPU
time — the H∞ block measured 0.12 s with one thread and 0.4–4.1 s with two on the same plant. Commands are timed
in wall-clock and CPU seconds (user + system of the subprocess), the blocks in CPU seconds of this process; the
ratio printed is command CPU / (sum of the three blocks), which a shared, loaded machine distorts less than
wall-clock time; "check−start" is the check's ratio with the interpreter start (the CPU of `fdi --help`) taken off.

Targets (2 cores): check ≤ 3 s and design ≤ 5 s at the aircraft size; within 3× the building blocks at
n = 200.

The commands run with byte-compiled modules (PYTHONPYCACHEPREFIX in the temporary directory, filled by
compileall and by one untimed run of the three commands on the aircraft-size model before the first timing),
as an installed package does; a PYTHONDONTWRITEBYTECODE environment would otherwise recompile some hundred
modules per command. The prefix holds the third-party modules' byte code too (numpy, scipy, matplotlib, …):
without the warm-up run, the first model's check and design compiled them (about 1–2 s of CPU each). ``--root DIR`` times the commands of another
checkout (e.g. the main branch, for a before/after table); the building blocks are always this checkout's.

Run:  PYTHONPATH=. .venv/bin/python bench/realsize.py [--root DIR] [n ...]   (default: aircraft 20 50 100 200)
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # before numpy is imported
    os.environ[_var] = "1"

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from fdi_cli.numerics.norms import hinf_norm  # noqa: E402
from fdi_cli.numerics.staircase import minimal_reduction  # noqa: E402
from fdi_cli.numerics.statespace import SS  # noqa: E402
from tests.aircraft import aircraft_plant  # noqa: E402
from tests.conftest import dump_spec, plant_spec_dict, random_plant  # noqa: E402

TIMEOUT = 900  # s per command
BLOCK_REPEATS = 3  # each building block: the least CPU of this many repetitions on the same data


def _env(root: Path, pycache: Path) -> dict:
    """The commands' environment: ``root`` first on the path (the subprocess also runs in ``root``, since
    ``python -m`` puts the working directory first), byte-compiled modules in ``pycache``."""
    env = dict(os.environ, PYTHONPATH=str(root), PYTHONPYCACHEPREFIX=str(pycache))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(root / "fdi_cli")], env=env, capture_output=True)
    return env


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _cli(env: dict, *args) -> tuple[float, float, int]:
    """(wall, CPU = user + system of the command, exit code)."""
    t0, c0 = time.perf_counter(), _children_cpu()
    try:
        p = subprocess.run([sys.executable, "-m", "fdi_cli", *args], capture_output=True, env=env, timeout=TIMEOUT,
                           cwd=env["PYTHONPATH"])
        rc = p.returncode
    except subprocess.TimeoutExpired:
        rc = -1
    return time.perf_counter() - t0, _children_cpu() - c0, rc


def _warm_up(env: dict, tmp: Path) -> None:
    """The three commands once, untimed, on the aircraft-size model: the byte code of every module they import
    (fdi's and the third-party ones) lands in the prefix before the first timing."""
    spec = dump_spec(plant_spec_dict(aircraft_plant("series"), "realsize_warm_up", None), tmp / "warm_up.yaml")
    for args in (("check", spec), ("design", spec, "--runs", "10", "--out", str(tmp / "rep_warm_up")), ("export", spec)):
        _cli(env, *args, "--json")


def _clear_caches() -> None:
    """Empty the numerics' result caches (eigenvalues, Schur forms, balancing by the bytes of A): a repetition
    must compute what the first call computed, as a command does once."""
    for name, mod in list(sys.modules.items()):
        if name.startswith("fdi_cli.") and mod is not None:
            for obj in list(vars(mod).values()):
                if callable(getattr(obj, "cache_clear", None)):
                    obj.cache_clear()


def _best_cpu(fn) -> float:
    """The least CPU time of BLOCK_REPEATS calls of ``fn`` (the same data each time, caches emptied before each)."""
    best = float("inf")
    for _ in range(BLOCK_REPEATS):
        _clear_caches()
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def _blocks(pl) -> dict:
    from slycot import ab08nd, ab13dd

    out = {"minreal": _best_cpu(lambda: minimal_reduction(pl.A, np.hstack([pl.B, pl.Ed, pl.Ef]), pl.C)),
           "pencil": _best_cpu(lambda: ab08nd(pl.n, pl.kd, pl.m, pl.A.copy(), pl.Ed.copy(), pl.C.copy(),
                                              pl.Fd.copy(), equil="S"))}
    shift = max(float(np.max(np.linalg.eigvals(pl.A).real)) + 1.0, 0.0)
    chan = SS(pl.A - shift * np.eye(pl.n), pl.Ed, pl.C, pl.Fd)
    out["hinf_fdi"] = _best_cpu(lambda: hinf_norm(chan))
    out["ab13dd"] = _best_cpu(lambda: ab13dd("C", "I", "S", "D" if np.any(chan.D) else "Z", chan.n, chan.n_inputs,
                                             chan.n_outputs, chan.A, np.eye(chan.n), chan.B, chan.C, chan.D, 1e-10))
    out["hinf"] = min(out["hinf_fdi"], out["ab13dd"])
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
    start, start_cpu, _ = _cli(env, "--help")
    print(f"commands of {root}; interpreter + import (fdi --help): {start:.2f} s wall, {start_cpu:.2f} s CPU")
    print("commands: wall s (CPU s); blocks: CPU s, best of 3, one BLAS thread (hinf = the cheaper of fdi's hinf_norm "
          "and AB13DD); ratios: command CPU / (minreal + pencil + hinf)")
    print(f"{'model':>9s} {'n':>4s} {'check':>13s} {'design':>13s} {'export':>13s} {'minreal':>8s} {'pencil':>7s} "
          f"{'hinf_fdi':>8s} {'ab13dd':>7s}  ratios check/design/export, check−start")
    with tempfile.TemporaryDirectory() as tmp:
        _warm_up(env, Path(tmp))
        for w in which:
            pl = aircraft_plant("series") if w == "aircraft" else _random(int(w))
            spec = dump_spec(plant_spec_dict(pl, f"realsize_{w}", None), Path(tmp) / f"{w}.yaml")
            b = _blocks(pl)
            runs = [_cli(env, "check", spec, "--json"),
                    _cli(env, "design", spec, "--runs", "10", "--out", str(Path(tmp) / f"rep_{w}"), "--json"),
                    _cli(env, "export", spec, "--json")]
            s = b["minreal"] + b["pencil"] + b["hinf"]
            codes = tuple(r[2] for r in runs)
            flags = "" if codes == (0, 0, 0) else "  exit codes " + "/".join(map(str, codes))
            cols = " ".join(f"{wall:6.2f} ({cpu:5.2f})" for wall, cpu, _ in runs)
            ratios = " ".join(f"{cpu / s:7.1f}" for _, cpu, _ in runs)
            print(f"{w:>9s} {pl.n:4d} {cols} {b['minreal']:8.3f} {b['pencil']:7.3f} {b['hinf_fdi']:8.3f} "
                  f"{b['ab13dd']:7.3f}  {ratios} {(runs[0][1] - start_cpu) / s:7.1f}{flags}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
