"""Kalman-filter residual generator (Ding 2008, Sec. 7.2, Alg. 7.1, eqs. 7.70–7.75; Ch. 7 digest [K1]).

* Ex 7.1 (vehicle lateral dynamics, T = 0.1, with the digest's corrected B_d = E_η = [−0.0653; 3.4462]):
  printed filter gain L = [[−0.0025, −0.0086], [0.0122, 0.9487]] to 2e−4, derived X, A L, Σ_r;
* the gain agrees with `control.dlqe` (which returns the predictor gain A L) and with an independent
  DARE solve on random plants; both realisations (predictor / filter form) give the same residual;
* the innovation of a fault-free simulation (fixed seed) is white with the reported covariance
  (sample covariance within 5 %, normalised autocorrelations at lags 1..10 within 4.5/√N);
* the time-varying recursion converges to the steady state; kalman_filter_run reproduces the
  steady-state innovations after convergence.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_plant
from scipy.linalg import solve_discrete_are

from fdi_cli.design.optimal.kalman import kalman_filter_run
from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.options import validate_options
from fdi_cli.model.plant import Fault, Plant

A71 = np.array([[0.6333, -0.0672], [2.0570, 0.6082]])
B71 = np.array([[-0.0653], [3.4462]])
C71 = np.array([[-152.7568, 1.2493], [0, 1.0]])
D71 = np.array([[56.0], [0]])
Q71 = np.array([[0.0012]])
R71 = np.diag([0.0025, 1.2172e-5])


def ex71_plant():
    Ef = np.hstack([np.zeros((2, 2)), B71])
    Ff = np.hstack([np.eye(2), D71])
    faults = tuple(Fault(f"f{i + 1}", "process", i) for i in range(3))
    return Plant(A=A71, B=B71, C=C71, D=D71, Ed=np.zeros((2, 0)), Fd=np.zeros((2, 0)), Ef=Ef, Ff=Ff,
                 domain="discrete", ts=0.1, faults=faults, Bw=B71.copy(), Qw=Q71, Rv=R71)


def design(plant, **opts):
    m = get_method("kalman")
    return m.design(plant, validate_options(m.options, opts, "design", None))


def test_ex_7_1_steady_state_gain():
    res = design(ex71_plant())
    M = res.generator.matrices
    assert np.allclose(M["L"], [[-0.0025, -0.0086], [0.0122, 0.9487]], atol=2e-4)
    assert np.allclose(M["L"], [[-0.002503, -0.008584], [0.012155, 0.948773]], atol=2e-6)
    assert np.allclose(M["X"], [[5.19404e-6, -2.704898e-4], [-2.704898e-4, 1.425573e-2]], rtol=1e-5)
    assert np.allclose(M["L_predictor"], [[-0.002402, -0.069194], [0.002244, 0.559387]], atol=2e-6)
    assert np.allclose(M["Sigma_r"], [[0.249191, 0.059129], [0.059129, 0.014268]], atol=2e-6)
    ev = np.sort(np.abs(np.linalg.eigvals(A71 - M["L_predictor"] @ C71)))
    assert np.allclose(ev, [0.00086, 0.3115], atol=1e-4)
    assert res.checks["dare_relative_residual"] < 1e-12
    assert res.checks["known_input_decoupling"] < 1e-12


def test_gain_matches_control_dlqe():
    control = pytest.importorskip("control")
    Lp, P, _ = control.dlqe(A71, B71, C71, Q71, R71)
    M = design(ex71_plant()).generator.matrices
    assert np.allclose(M["L_predictor"], Lp, rtol=1e-9, atol=1e-12)
    assert np.allclose(M["X"], P, rtol=1e-9, atol=1e-14)


def _random_noisy(rng):
    n = int(rng.integers(2, 9))
    m = int(rng.integers(1, 4))
    pl = random_plant(rng, n=n, m=m, ku=1, kd=0, kf=2, domain="discrete", feedthrough=True)
    q = int(rng.integers(1, 3))
    Bw = rng.standard_normal((n, q))
    W = rng.standard_normal((q, q))
    V = rng.standard_normal((m, m))
    from dataclasses import replace

    Qw, Rv = W @ W.T + 0.1 * np.eye(q), V @ V.T + 0.1 * np.eye(m)
    return replace(pl, Bw=Bw, Qw=(Qw + Qw.T) / 2, Rv=(Rv + Rv.T) / 2)


def test_random_plants_gain_vs_dare_and_dlqe():
    control = pytest.importorskip("control")
    rng = np.random.default_rng(71)
    for _ in range(30):
        pl = _random_noisy(rng)
        M = design(pl).generator.matrices
        Q = pl.Bw @ pl.Qw @ pl.Bw.T
        X = solve_discrete_are(pl.A.T, pl.C.T, Q, pl.Rv)
        L = X @ pl.C.T @ np.linalg.inv(pl.C @ X @ pl.C.T + pl.Rv)
        assert np.allclose(M["L"], L, rtol=1e-8, atol=1e-10 * np.abs(L).max())
        Qs = (Q + Q.T) / 2  # control.dare insists on exact symmetry of G QN Gᵀ
        Lp, _, _ = control.dlqe(pl.A, np.eye(pl.n), pl.C, Qs, pl.Rv)
        assert np.allclose(M["L_predictor"], Lp, rtol=1e-7, atol=1e-9 * np.abs(Lp).max())


def _simulate(pl, N, rng):
    n, m = pl.n, pl.m
    x = np.zeros(n)
    u = rng.standard_normal((N, pl.ku))
    y = np.zeros((N, m))
    Lw = np.linalg.cholesky(pl.Qw)
    Lv = np.linalg.cholesky(pl.Rv)
    for k in range(N):
        y[k] = pl.C @ x + pl.D @ u[k] + Lv @ rng.standard_normal(m)
        x = pl.A @ x + pl.B @ u[k] + pl.Bw @ (Lw @ rng.standard_normal(pl.Bw.shape[1]))
    return u, y


@pytest.mark.parametrize("form", ["predictor", "filter"])
def test_innovation_is_white_with_reported_covariance(form):
    from fdi_cli.simulate.lti import simulate

    rng = np.random.default_rng(2008)
    pl = ex71_plant()
    res = design(pl, form=form)
    N = 40000
    u, y = _simulate(pl, N, rng)
    r = simulate(res.generator.system, np.hstack([u, y]))[0][500:]  # skip the initial transient
    Sr = res.generator.matrices["Sigma_r"]
    S = np.cov(r.T)
    assert np.allclose(S, Sr, rtol=0.05, atol=0.05 * np.sqrt(np.outer(np.diag(Sr), np.diag(Sr))).max() * 0.1)
    # whiten and test autocorrelation at lags 1..10
    W = np.linalg.inv(np.linalg.cholesky(Sr))
    e = r @ W.T
    Ne = e.shape[0]
    bound = 4.5 / np.sqrt(Ne)
    for lag in range(1, 11):
        Rl = e[lag:].T @ e[:-lag] / Ne
        assert np.abs(Rl).max() < bound, (lag, Rl)
    assert np.abs(e.mean(axis=0)).max() < bound


def test_forms_give_the_same_residual():
    pl = ex71_plant()
    g1 = design(pl, form="predictor").generator.system
    g2 = design(pl, form="filter").generator.system
    for z in (0.3 + 0.5j, -0.8 + 0.1j, 1.1j):
        assert np.allclose(g1.freqresp([z])[0], g2.freqresp([z])[0], rtol=1e-10, atol=1e-12)


def test_time_varying_converges_and_run_matches():
    rng = np.random.default_rng(5)
    pl = ex71_plant()
    res = design(pl, steady_state=False, P0=(10 * np.eye(2)).tolist())
    c, M = res.checks, res.generator.matrices
    assert c["time_varying_converged_at"] is not None and c["time_varying_final_gain_error"] < 1e-8
    assert M["L_sequence"].shape[1:] == (2, 2)
    u, y = _simulate(pl, 400, rng)
    out = kalman_filter_run(pl.A, pl.B, pl.C, pl.D, pl.Bw @ pl.Qw @ pl.Bw.T, pl.Rv, u, y, P0=10 * np.eye(2))
    from fdi_cli.simulate.lti import simulate

    r_ss = simulate(res.generator.system, np.hstack([u, y]))[0]
    # after convergence the two innovation sequences coincide (the initial-state error decays)
    assert np.allclose(out["innovation"][200:], r_ss[200:], atol=1e-8 * np.abs(r_ss).max())
    assert np.allclose(out["Sigma_r"][-1], M["Sigma_r"], rtol=1e-8)


def test_continuous_plant_is_sampled_and_noise_required():
    rng = np.random.default_rng(9)
    pl = random_plant(rng, n=3, m=2, ku=1, kd=0, kf=1, domain="continuous", ts=0.05)
    with pytest.raises(MethodNotApplicable, match="measurement-noise"):
        design(pl)
    res = design(pl, R=np.eye(2).tolist(), Q=[[1.0]], E_eta=[[1.0], [0.0], [0.0]])
    assert res.generator.system.discrete and res.generator.system.ts == 0.05
    with pytest.raises(MethodNotApplicable, match="positive definite"):
        design(pl, R=[[1.0, 0], [0, 0]])
