"""Pipeline GLR thresholds (Ding 2008, Sec. 10.4, Algs 10.6–10.12) and the adaptive threshold for
stochastically uncertain plants (Sec. 11.2, Alg. 11.4): book reproductions and fault-free Monte Carlo.

* kf-glr on Ex. 10.1 (discrete DTS200, T = 1 s, Kalman residual, s = 15): the digest's consistent numbers
  δ̄² = 0.31885 / 1.27710, J_th = 26.8179 (dof 16) / 66.8979 (dof 48), tolerance 1e-3 (digest §2.1);
* parity-glr = the library's Alg 10.11 (glr.parity_glr_threshold) on the pipeline's parity design (1e-9);
* FAR (per sample, seeded): inside the 99 % binomial interval around α for L_f = 0 (exact χ² level),
  ≤ α for L_f > 0 (bound) — three-tank benchmark (coloured residual) and the discrete parity design;
* markov-adaptive on a small stochastic plant: the exact E J²(k) agrees with a Monte Carlo that samples
  p(k) (5 %), and the per-sample FAR ≤ α at every sample.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.stats import binom

from fdi_cli import pipeline
from fdi_cli.evaluation.functions import evaluate
from fdi_cli.evaluation.statistical import glr_algorithms as glr
from fdi_cli.spec import load_spec

AD = expm(np.array([[-0.0085, 0, 0.0085], [0, -0.0195, 0.0084], [0.0085, 0.0084, -0.0169]]))


def _mat(M):
    return "[" + ", ".join("[" + ", ".join(f"{x:.15g}" for x in row) + "]" for row in np.atleast_2d(M)) + "]"


def _ex101_spec(tmp_path, m, method="kalman", thr="kf-glr", window=16, opts="{}", far=0.05, far_per="sample"):
    """Ex. 10.1 as a discrete spec: x(k+1) = A_d x + η, y = C x + ν, Σ_η = Σ_ν = 0.1 I, sensor faults."""
    outs = ", ".join(f"y{i + 1}" for i in range(m))
    faults = "\n".join(f"  - {{name: f{i + 1}, kind: sensor, output: y{i + 1}}}" for i in range(m))
    p = tmp_path / f"ex101_{m}_{method}.yaml"
    p.write_text(f"""fdi: 1
name: ex101_{m}
plant:
  domain: discrete
  ts: 1.0
  states: [h1, h2, h3]
  inputs: [Q1, Q2]
  outputs: [{outs}]
  A: {_mat(AD)}
  B: [[0.0065, 0.0], [0.0, 0.0065], [0.0, 0.0]]
  C: {_mat(np.eye(3)[:m])}
  D: {_mat(np.zeros((m, 2)))}
noise:
  process: {{B: {_mat(np.eye(3))}, covariance: {_mat(0.1 * np.eye(3))}}}
  measurement: {{covariance: {_mat(0.1 * np.eye(m))}}}
faults:
{faults}
design: {{method: {method}}}
evaluation:
  function: chi2
  window: {window}
  threshold: {{method: {thr}, far: {far}, far_per: {far_per}, options: {opts}}}
simulation:
  duration: 60.0
  input: {{kind: step, value: [5.0, 5.0], start: 0.0}}
  runs: 10
  seed: 1
""")
    spec = load_spec(str(p))
    return spec, pipeline.design_one(spec, spec.designs[0])


def _per_sample_far(spec, d, th, runs, stream=9, samples=(-1,)):
    from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs

    base = fault_free_runs(SimulationSetup(spec.plant, None, d.result.generator.system, spec.simulation, runs, 5,
                                           spec.plant.ts), stream)[0]
    from fdi_cli.evaluation.functions import prepare_options

    opts = prepare_options(spec.evaluation["function"], spec.evaluation.get("options") or {}, d.form, spec.plant)
    J = evaluate(base.r, spec.evaluation["function"], th["window_samples"], opts)
    return float((J[:, list(samples)] > th["value"]).mean())


@pytest.mark.parametrize("m,Lf,d2,jth,dof", [(1, 0.05, 0.31885, 26.8179, 16), (3, 0.1, 1.27710, 66.8979, 48)])
def test_kf_glr_reproduces_ex101_consistent(tmp_path, m, Lf, d2, jth, dof):
    spec, d = _ex101_spec(tmp_path, m, opts=f"{{fault_bound: {Lf}}}")
    th, _, _ = pipeline.assess(spec, d, runs=4)
    assert th["whitened_statistic"] and th["dof"] == dof
    assert abs(th["delta2"] - d2) < 1e-3 and abs(th["value"] - jth) < 1e-3
    assert th["far_bound_gamma_rule"] > 0.99  # Alg 10.7: the Γ > L̄_f² rule's bound is useless (digest §2.1)


def test_parity_glr_matches_alg_10_11_and_far(tmp_path):
    spec, d = _ex101_spec(tmp_path, 3, method="parity", thr="parity-glr", window=1, opts="{fault_bound: 0.1}",
                          far=0.02)
    th, _, _ = pipeline.assess(spec, d, runs=4)
    s, V = d.result.checks["order_s"], d.result.generator.matrices["parity_vectors"]
    ref = glr.parity_glr_threshold(AD, None, np.eye(3), None, np.zeros((3, 3)), np.eye(3), 0.1 * np.eye(3),
                                   0.1 * np.eye(3), V, s, 0.1, 0.02)
    assert th["parity_order_s"] == s and th["dof"] == ref["dof"] == V.shape[0]
    assert abs(th["value"] - ref["value"]) < 1e-9 * ref["value"] and abs(th["delta2"] - ref["delta2"]) < 1e-9
    # fault-free FAR: L_f = 0 exact level (binomial interval), L_f = 0.1 a bound
    spec.evaluation["threshold"]["options"] = {"fault_bound": 0.0}
    th0, _, _ = pipeline.assess(spec, d, runs=4)
    runs, samples = 4000, (-1, -11, -21)
    far0 = _per_sample_far(spec, d, th0, runs, samples=samples)
    lo, hi = binom.ppf([0.005, 0.995], runs * len(samples), 0.02) / (runs * len(samples))
    assert lo <= far0 <= hi, far0
    assert _per_sample_far(spec, d, th, runs, samples=samples) <= 0.02


def test_kf_glr_three_tank_far(tmp_path):
    """Benchmark (continuous, ts = 0.2, coloured residual → triangle bound when L_f > 0)."""
    spec = load_spec("three_tank")
    spec.simulation["duration"] = 40.0
    spec.simulation["scenarios"] = []
    d = pipeline.design_one(spec, spec.designs[0])
    spec.evaluation["function"] = "chi2"
    spec.evaluation["options"] = {}
    far, runs = 0.02, 3000
    spec.evaluation["threshold"] = {"method": "kf-glr", "far": far, "far_per": "sample",
                                    "options": {"disturbances": "ignore", "fault_bound": 0.0}}
    th0, _, _ = pipeline.assess(spec, d, runs=4)
    spec.evaluation["threshold"]["options"] = {"disturbances": "ignore", "fault_bound": 0.1,
                                               "faults": ["f1", "f2", "f3"]}
    th1, _, _ = pipeline.assess(spec, d, runs=4)
    assert th1["value"] > th0["value"] and th1["fault_window_samples"] == 16
    f0 = _per_sample_far(spec, d, th0, runs)
    lo, hi = binom.ppf([0.005, 0.995], runs, far) / runs
    assert lo <= f0 <= hi, (f0, th0["distribution"])
    assert _per_sample_far(spec, d, th1, runs) <= far


def test_kf_glr_rejects_other_functions(tmp_path):
    from fdi_cli.errors import NumericsError

    spec, d = _ex101_spec(tmp_path, 1)
    spec.evaluation["function"] = "peak"
    with pytest.raises(NumericsError):
        pipeline.assess(spec, d, runs=2)


STOCH = """fdi: 1
name: stoch_small
plant:
  domain: discrete
  ts: 0.1
  states: [x1, x2]
  inputs: [u1]
  outputs: [y1, y2]
  A: [[0.8, 0.2], [-0.1, 0.7]]
  B: [1.0, 0.5]
  C: [[1.0, 0.0], [0.0, 1.0]]
  D: [0.0, 0.0]
noise:
  measurement: {covariance: [[0.01, 0.0], [0.0, 0.01]]}
faults:
  - {name: f1, kind: sensor, output: y1}
uncertainty:
  stochastic:
    terms:
      - {A: [[0.1, 0.0], [0.05, 0.1]], B: [0.2, 0.1], C: [[0.1, 0.0], [0.0, 0.0]], D: [0.05, 0.0], variance: 0.5}
design: {method: fdf, options: {poles: [0.3, 0.4]}}
evaluation:
  function: FUNC
  window: 1.0
  threshold: {method: markov-adaptive, far: 0.05, far_per: sample}
simulation:
  duration: 15.0
  input: {kind: sine, amplitude: [1.0], frequency: 0.3}
  runs: 10
  seed: 1
"""


def _stochastic_mc(spec, gen, u, runs, rng):
    """Fault-free residuals of the stochastic plant: p(k) ~ N(0, σ²) drawn per sample and run (same p(k) in
    the state and output equations), measurement noise v ~ N(0, R_v)."""
    pl, U = spec.plant, spec.plant.meta["uncertainty"]
    T = u.shape[0]
    x = np.zeros((runs, pl.n))
    xg = np.zeros((runs, gen.n))
    Lv = np.linalg.cholesky(pl.Rv)
    r = np.empty((runs, T, gen.n_outputs))
    t1 = U.terms[0]
    for k in range(T):
        p = rng.standard_normal((runs, 1)) * U.stds[0]
        uk = np.broadcast_to(u[k], (runs, pl.ku))
        A = pl.A[None] + p[:, :, None] * t1["A"][None]
        B = pl.B[None] + p[:, :, None] * t1["B"][None]
        C = pl.C[None] + p[:, :, None] * t1["C"][None]
        D = pl.D[None] + p[:, :, None] * t1["D"][None]
        y = (np.einsum("rij,rj->ri", C, x) + np.einsum("rij,rj->ri", D, uk)
             + rng.standard_normal((runs, pl.m)) @ Lv.T)
        z = np.hstack([uk, y])
        r[:, k] = xg @ gen.C.T + z @ gen.D.T
        xg = xg @ gen.A.T + z @ gen.B.T
        x = np.einsum("rij,rj->ri", A, x) + np.einsum("rij,rj->ri", B, uk)
    return r


@pytest.mark.parametrize("func", ["average", "rms"])
def test_markov_adaptive_moments_and_far(tmp_path, func):
    p = tmp_path / "stoch.yaml"
    p.write_text(STOCH.replace("FUNC", func))
    spec = load_spec(str(p))
    d = pipeline.design_one(spec, spec.designs[0])
    th, _, sig = pipeline.assess(spec, d, runs=4)
    assert th["adaptive"] and th["mean_square_radius"] < 1
    series = np.asarray(sig["threshold"])
    t = sig["t"]
    from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs

    exo = fault_free_runs(SimulationSetup(spec.plant, None, d.result.generator.system, spec.simulation, 1, 1,
                                          spec.plant.ts), 1)[2]
    u = np.asarray(exo.common, float).reshape(t.size, -1)
    runs = 4000
    r = _stochastic_mc(spec, d.result.generator.system, u, runs, np.random.default_rng(11))
    J = evaluate(r, func, th["window_samples"], {})
    EJ2_mc = (J ** 2).mean(axis=0)
    EJ2 = th["far_per_sample_target"] * series ** 2  # J_th² α = E J²
    k = slice(20, None)
    rel = np.abs(EJ2_mc[k] / EJ2[k] - 1)
    assert float(np.median(rel)) < 0.03 and float(rel.max()) < 0.12, (float(np.median(rel)), float(rel.max()))
    # the thresholds follow u: adaptive, not constant
    assert series[k].max() > 1.2 * series[k].min()
    # Markov: FAR ≤ α at every sample (the bound is loose: far below α in practice)
    rate = (J > series[None]).mean(axis=0)
    lo_hi = binom.ppf(0.995, runs, 0.05) / runs
    assert float(rate.max()) <= lo_hi and float(rate.mean()) <= 0.05


def test_markov_adaptive_needs_stochastic_uncertainty(tmp_path):
    from fdi_cli.errors import NumericsError

    spec, d = _ex101_spec(tmp_path, 1, thr="markov-adaptive")
    spec.evaluation["function"] = "average"
    with pytest.raises(NumericsError, match="stochastic"):
        pipeline.assess(spec, d, runs=2)
