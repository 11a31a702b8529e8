"""Registry of threshold methods (``evaluation.threshold.method``).

Each module listed in ``_THRESHOLD_MODULES`` has a module-level ``THRESHOLDS = [ThresholdMethod(...)]``.
A method receives a :class:`ThresholdContext` (everything the theory
may need: the internal form, the evaluation function, a way to draw independent fault-free runs)
and returns a dict with ``value`` — a number, or an array over the time grid for adaptive
thresholds (threshold generators, Ding 2008, Sec. 9.8) — and a ``basis`` sentence that the report
prints; every other key is reported as is.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class ThresholdContext:
    plant: object  # Plant
    form: object  # InternalForm of the generator (d, f, w, v -> r)
    generator: object  # SS [u; y] -> r
    function: str  # evaluation function name
    nw: int  # window in samples
    window_measure: float  # window in seconds (continuous plants) or samples (discrete)
    options: dict  # validated threshold options
    far: float | None
    evaluate: Callable  # r (runs, N, nr) -> J (runs, N)
    fault_free: Callable | None  # (runs, stream) -> Runs (independent fault-free runs); None without simulation
    known_input: np.ndarray | None  # (N, nu) known input (or reference) over the simulation grid
    t: np.ndarray | None  # the simulation time grid
    default_runs: int = 200
    seed: int = 1
    uncertainty: dict | None = None  # the spec's uncertainty section (kind + matrices)
    plant_input: np.ndarray | None = None  # (N, k_u) plant input u of a fault-free run (differs from
    #                                        known_input in closed loop, where that is the reference)
    fault_free_sampled: Callable | None = None  # (runs, stream) -> Runs on plants sampled from the declared
    #                                             norm-bounded/polytopic/parametric uncertainty; None without one
    far_per: str = "run"  # convention of ``far`` (fdi_cli.evaluation.far): per run of the duration, or per sample


@dataclass(frozen=True)
class ThresholdMethod:
    name: str
    section: str
    summary: str
    options: object  # fdi_cli.spec.schema.Map
    compute: Callable  # (ThresholdContext) -> dict
    needs_simulation: bool = False
    far_per: tuple[str, ...] = ("run", "sample")  # the FAR conventions it accepts (() = it takes no FAR)


_THRESHOLD_MODULES = (
    "fdi_cli.evaluation.norm.threshold_generator",
    "fdi_cli.evaluation.statistical.glr_thresholds",
    "fdi_cli.evaluation.statistical.randomized",
    "fdi_cli.evaluation.statistical.chi2",
    "fdi_cli.evaluation.statistical.stochastic_adaptive",
    "fdi_cli.evaluation.norm.nominal",
)


def _modules() -> tuple[str, ...]:
    return _THRESHOLD_MODULES


def all_thresholds() -> list[ThresholdMethod]:
    out = []
    for mod in _modules():
        out.extend(importlib.import_module(mod).THRESHOLDS)  # every module declares its list
    return out


def threshold_names() -> list[str]:
    return [t.name for t in all_thresholds()]


def get_threshold(name: str) -> ThresholdMethod:
    for t in all_thresholds():
        if t.name == name:
            return t
    raise KeyError(name)
