"""Wall and CPU seconds of the default design (a spec with a ``simulation`` section and no method: the design
selection of fdi_cli/pipeline.py) at realistic sizes, beside its building blocks measured in the same run.

Models: the aircraft-size plant of tests/aircraft.py (series form: n = 26, 16 inputs, 6 outputs, 3 winds, 8 actuator
faults) and the seeded random plants of bench/realsize.py (n = 50, 100, 200; 25 inputs, 6 outputs, 2 disturbances,
4 actuator faults), each with a simulation of 10 s (ts = 0.01 s), 200 runs and two scenarios (a step of size 10 on
the first two faults at 5 s). The command runs as a subprocess (``python -m fdi_cli design SPEC --json``, one BLAS
thread), timed in wall-clock and CPU seconds (user + system of the child). Building blocks, in this process on the
same spec (one BLAS thread): one full design of ``fdf`` (fdi_cli.pipeline.design_one: the design, its residual
scaling and achieved indices) and one assessment of it with the spec's 200 runs (fdi_cli.pipeline.assess: norm
threshold and Monte Carlo), the work a spec that names ``fdf`` costs. The ratio printed is the default design's CPU
over the sum of the two blocks: what the selection adds on top of designing and assessing one method (the
interpreter start, the structural check and the report are in the command's time too).

Targets (2 idle cores): the default design ≤ 10 s wall at the aircraft size, ≤ 60 s wall at n = 200.
``--root DIR`` times the command of another checkout (e.g. the main branch, for a before/after table); the blocks
are always this checkout's.

Run:  PYTHONPATH=. .venv/bin/python bench/selection.py [--root DIR] [aircraft | n ...]   (default: aircraft 50 200)
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # before numpy is imported
    os.environ[_var] = "1"

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
from realsize import _cli, _env, _random  # noqa: E402

from tests.aircraft import aircraft_plant  # noqa: E402
from tests.conftest import dump_spec, plant_spec_dict  # noqa: E402

SIMULATION = {"duration": 10.0, "runs": 200, "seed": 1}


def _spec(which: str, folder: Path) -> tuple[str, int]:
    """The spec file of one model (no method, the simulation above) and its number of states."""
    pl = aircraft_plant("series") if which == "aircraft" else _random(int(which))
    sim = dict(SIMULATION, scenarios=[{"name": f"{f.name}_step", "fault": f.name, "shape": "step", "start": 5.0,
                                       "magnitude": 10.0} for f in pl.faults[:2]])
    return dump_spec(plant_spec_dict(pl, f"selection_{which}", None, simulation=sim), folder / f"{which}.yaml"), pl.n


def _blocks(path: str) -> tuple[float, float]:
    """CPU seconds of one full fdf design and of its assessment with the spec's runs, in this process."""
    from fdi_cli.pipeline import assess, design_one
    from fdi_cli.spec import load_spec

    spec = load_spec(path)
    t0 = time.process_time()
    d = design_one(spec, spec.designs[0], "fdf")
    t1 = time.process_time()
    with np.errstate(all="ignore"):
        assess(spec, d, None, None)
    return t1 - t0, time.process_time() - t1


def _selection(out: Path) -> str:
    """The winner and the counts of result.json's design_selection."""
    try:
        sel = json.loads((out / "result.json").read_text())["design_selection"]
    except (OSError, KeyError, ValueError):
        return "no result.json"
    return (f"{sel['winner']}: {sel.get('assessed', '?')} assessed, {sel.get('screened_out', 0)} screened out, "
            f"{sel.get('skipped', 0)} skipped, {sel.get('failed', 0)} failed of {len(sel['candidates'])}")


def main(argv):
    root = ROOT
    if argv[:1] == ["--root"]:
        root, argv = Path(argv[1]).resolve(), argv[2:]
    which = argv or ["aircraft", "50", "200"]
    tmp_cache = tempfile.TemporaryDirectory()
    env = _env(root, Path(tmp_cache.name))
    print(f"default design (`fdi design SPEC --json`, no method) of {root}; blocks: CPU s in this process")
    print(f"{'model':>9s} {'n':>4s} {'design wall':>11s} {'CPU':>7s} {'fdf design':>10s} {'fdf assess':>10s} "
          f"{'ratio':>6s}  selection")
    with tempfile.TemporaryDirectory() as tmp:
        for w in which:
            spec, n = _spec(w, Path(tmp))
            design, assessment = _blocks(spec)
            out = Path(tmp) / f"rep_{w}"
            wall, cpu, rc = _cli(env, "design", spec, "--out", str(out), "--json")
            flag = "" if rc in (0, 1) else f"  exit code {rc}"
            print(f"{w:>9s} {n:4d} {wall:11.2f} {cpu:7.2f} {design:10.2f} {assessment:10.2f} "
                  f"{cpu / (design + assessment):6.2f}  {_selection(out)}{flag}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
