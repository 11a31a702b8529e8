"""Smallest detectable fault (issue #19, item 3; fdi_cli.evaluation.detectable).

The property: a constant fault of 1.05 × the smallest detectable constant size is detected in every run with a
worst-case admissible disturbance (constant at the bound in the direction that hides the fault, the opposite
sign, and random piecewise-constant ones within the bound), and one of 0.5 × is not guaranteed: a constructed
admissible disturbance hides it. The residual is simulated from the design's internal form (d, f → r), so the
disturbance is exactly the constructed one.

* a one-state plant whose disturbance enters like the actuator fault, with a first-order residual (positive
  impulse response: the peak-to-peak gain equals the DC gain, the bound is tight): 0.5 × is hidden exactly;
* the inverted pendulum's actuator fault (friction enters like the actuator, E_d = B, Example 9.3 bound).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import dump_spec

from fdi_cli.evaluation.functions import evaluate
from fdi_cli.model.plant import zoh
from fdi_cli.numerics.norms import stable_part
from fdi_cli.numerics.statespace import SS
from fdi_cli.pipeline import run_design
from fdi_cli.simulate.lti import simulate
from fdi_cli.simulate.montecarlo import window_samples
from fdi_cli.spec import load_spec

DELTA = 0.5
ONSET = 10.0


def _tight_spec() -> dict:
    return {
        "fdi": 1, "name": "tight",
        "plant": {"domain": "continuous", "ts": 0.01, "A": [[-1.0]], "B": [[1.0]], "C": [[1.0]], "D": [[0.0]]},
        "disturbances": [{"name": "d", "B": [1.0], "D": [0.0], "bound": {"peak": DELTA}}],
        "faults": [{"name": "fa", "kind": "actuator", "input": "u1"}],
        "design": {"method": "fdf", "options": {"poles": [-3.0]}},
        "evaluation": {"function": "peak", "window": 1.0, "threshold": {"method": "norm"}},
        "simulation": {"duration": 30.0, "runs": 10, "seed": 1,
                       "scenarios": [{"name": "s", "fault": "fa", "shape": "step", "start": ONSET, "magnitude": 1.0}]},
    }


def _residual_J(spec, out, fault: str, phi: float, d: np.ndarray) -> np.ndarray:
    """J of r for the fault stepping to ``phi`` at ONSET and the disturbance samples ``d`` (runs, N, k_d)."""
    plant, form = spec.plant, out.primary.form
    g = next(g for g in plant.disturbances)
    cols = [form.slices["d"].start + c for c in g.cols] + [form.slices["f"].start + plant.fault(fault).column]
    sys = stable_part(form.system.columns(cols), "test")
    Ad, Bd = zoh(sys.A, sys.B, plant.ts)
    N = d.shape[1]
    f = np.where(np.arange(N) * plant.ts >= ONSET, phi, 0.0)
    w = np.concatenate([d, np.broadcast_to(f[None, :, None], (d.shape[0], N, 1))], axis=2)
    r = simulate(SS(Ad, Bd, sys.C, sys.D, plant.ts), w)
    ev = spec.evaluation
    return evaluate(r, ev["function"], window_samples(ev.get("window"), plant.ts))


def _disturbances(direction: np.ndarray, delta: float, N: int, ts: float, rng) -> np.ndarray:
    """Admissible peak-bounded disturbances: ±δ·direction constant, and random piecewise-constant ones."""
    steps = max(1, int(round(1.0 / ts)))
    rand = rng.uniform(-1, 1, (20, N // steps + 1, direction.size)).repeat(steps, axis=1)[:, :N]
    rand *= delta / np.maximum(np.linalg.norm(rand, axis=2, keepdims=True), 1.0)
    const = np.stack([np.broadcast_to(s * delta * direction, (N, direction.size)) for s in (-1.0, 1.0)])
    return np.concatenate([const, rand])


def _design(tmp_path, data):
    spec = load_spec(dump_spec(data, tmp_path / f"{data['name']}.yaml"))
    return spec, run_design(spec, runs=10)


def test_tight_plant_1p05_detected_0p5_hidden(tmp_path):
    spec, out = _design(tmp_path, _tight_spec())
    size = out.primary.smallest_detectable["fa"]
    th = out.threshold["value"]
    # R_d = R_f = V/(s + 3) here (V the fdf post-filter, a scalar), times the residual scaling s: J_d,max = J_th =
    # s V δ/3 (up to the quadrature of the peak gain), R_f(0) = s V/3; the size depends on neither
    V = float(np.asarray(out.primary.result.generator.matrices["V"]).item())
    assert th == pytest.approx(out.primary.scaling["factor"] * abs(V) * DELTA / 3, rel=1e-3)
    assert size["constant"] == pytest.approx(2 * DELTA, rel=1e-3)
    assert size["step"]["magnitude"] >= size["constant"] * (1 - 1e-6)  # the step response rises monotonically
    assert size["sinusoidal"]["magnitude"] > size["constant"]
    N = int(round(30.0 / spec.plant.ts))
    after = np.arange(N) * spec.plant.ts >= ONSET
    d = _disturbances(np.ones(1), DELTA, N, spec.plant.ts, np.random.default_rng(0))
    J = _residual_J(spec, out, "fa", 1.05 * size["constant"], d)
    assert (J[:, after] > th).any(axis=1).all()  # every worst-case run detects
    J0 = _residual_J(spec, out, "fa", 0.0, d)
    assert (J0 <= th).all()  # the disturbances are admissible: no false alarm without the fault
    hidden = _residual_J(spec, out, "fa", 0.5 * size["constant"], d[:1])  # d = -δ cancels f = δ in r
    assert (hidden[0, after] <= th).all()


def test_inverted_pendulum_actuator_fault(tmp_path):
    import yaml

    from fdi_cli.spec import resolve_spec_path

    data = yaml.safe_load(resolve_spec_path("inverted_pendulum").read_text())
    data["simulation"]["runs"] = 10
    spec, out = _design(tmp_path, data)
    size = out.primary.smallest_detectable["f_A"]
    th = out.threshold["value"]
    delta = spec.plant.disturbances[0].bound
    ts = spec.plant.ts
    N = int(round(data["simulation"]["duration"] / ts))
    after = np.arange(N) * ts >= ONSET
    d = _disturbances(np.ones(1), delta, N, ts, np.random.default_rng(1))
    J = _residual_J(spec, out, "f_A", 1.05 * size["constant"], d)
    assert (J[:, after] > th).any(axis=1).all()
    assert (_residual_J(spec, out, "f_A", 0.0, d) <= th).all()
    # the friction enters like the actuator (E_d = B): a constant friction of -δ cancels an actuator offset of δ
    # exactly, and 0.5 × the smallest size is at least δ-sized, so a constant friction hides a fault of size δ
    assert 0.5 * size["constant"] >= delta
    hidden = _residual_J(spec, out, "f_A", delta, d[:1])
    assert (hidden[0, after] <= th).all()
