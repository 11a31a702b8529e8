"""The certificate of the stochastic designs (Ding 2008, Sec. 8.5, Thms 8.2–8.3, Alg. 8.3 and 8.4) in
``fdi export --json``: a mean-square bound (kind says so, ``gamma_dr`` null: no H∞ bound of d → r), the numbers the
design reports in its checks, and bounds that hold for the exported generator.

Independent check: the exported generator [u; y] → r is composed here (numpy) with the plant of the raw spec dict,
x(k+1) = (A + Σ p_i A_i) x + B u + E_d d + E_f f, y = C x + D u + F_d d + F_f f, p_i(k) zero-mean white of the declared
variance. The mean and the second moment of [x; x_g] are propagated exactly (p_i(k) is independent of the state at
k), for impulses in every input channel and random input sequences, x(0) = x_g(0) = 0; the reference residual
r_ref is the reference FDF (the exported L_opt, V_opt) on the nominal plant. Every bound is checked at every sample
to (1 + 1e-6) of its right-hand side (plus 1e-12 absolute). The exact propagation itself is checked against a Monte
Carlo over 20000 realisations of p (6 standard errors). For Alg. 8.4, α is also checked against the H∞ norm of the
mean error system [d; f] → r̄ − r_ref (a 4000-point grid on the unit circle: a lower bound of the norm). Measured
(seed 23): the bounds hold with room, α ≈ 7 × the mean error system's H∞ norm (0.41 against 3.05)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from test_uncertain_routes import SMALL, design_and_export, stochastic_spec

RTOL = 1e-6
STEPS = 60


@cache
def designed(method: str):
    d = stochastic_spec(23, controller=False, **SMALL)
    return (d,) + design_and_export(d, method)


def composed(d, e):
    """(M0, [M_i], N0, H0, [H_i], J0, variances, (A_ref, B_ref, C_ref, D_ref)): z = [x; x_g], w = [u; d; f]."""
    pl, dist = d["plant"], d["disturbances"][0]
    A, B, C = (np.array(pl[k], float) for k in "ABC")
    n, m, ku = A.shape[0], C.shape[0], B.shape[1]
    D = np.zeros((m, ku))
    Ed, Fd = np.array(dist["B"], float), np.array(dist["D"], float)
    Ef = np.hstack([np.zeros((n, 1)), B[:, :1]])  # faults: sensor y1, actuator u1
    Ff = np.hstack([np.eye(m)[:, :1], D[:, :1]])
    Ag, Bg, Cg, Dg = (np.atleast_2d(np.array(e[k], float)) for k in "ABCD")
    ng = Ag.shape[0]
    Bu, By, Du, Dy = Bg[:, :ku], Bg[:, ku:], Dg[:, :ku], Dg[:, ku:]
    M0 = np.block([[A, np.zeros((n, ng))], [By @ C, Ag]])
    N0 = np.block([[B, Ed, Ef], [Bu + By @ D, By @ Fd, By @ Ff]])
    H0 = np.hstack([Dy @ C, Cg])
    J0 = np.hstack([Du + Dy @ D, Dy @ Fd, Dy @ Ff])
    terms = d["uncertainty"]["stochastic"]["terms"]
    Ms = [np.block([[np.array(t["A"], float), np.zeros((n, ng))], [np.zeros((ng, n + ng))]]) for t in terms]
    Hs = [np.zeros_like(H0) for _ in terms]
    var = [float(t["variance"]) for t in terms]
    L, V = np.array(e["matrices"]["L_opt"], float), np.array(e["matrices"]["V_opt"], float)
    ref = (A - L @ C, np.hstack([np.zeros((n, ku)), Ed - L @ Fd, Ef - L @ Ff]), V @ C,
           np.hstack([np.zeros((V.shape[0], ku)), V @ Fd, V @ Ff]))
    return M0, Ms, N0, H0, Hs, J0, var, ref


def moments(sysc, W):
    """(r̄(k), E‖r(k) − r̄(k)‖², r_ref(k)) for the input sequence W (STEPS × k_w), exactly."""
    M0, Ms, N0, H0, Hs, J0, var, (Ar, Br, Cr, Dr) = sysc
    nz = M0.shape[0]
    mz, S, xr = np.zeros(nz), np.zeros((nz, nz)), np.zeros(Ar.shape[0])
    rbar, rvar, rref = [], [], []
    for w in W:
        rbar.append(H0 @ mz + J0 @ w)
        rref.append(Cr @ xr + Dr @ w)
        v = np.trace(H0 @ (S - np.outer(mz, mz)) @ H0.T)
        v += sum(s2 * np.trace(H @ S @ H.T) for H, s2 in zip(Hs, var))  # the output terms are zero here
        rvar.append(v)
        Sn = M0 @ S @ M0.T + np.outer(M0 @ mz, N0 @ w) + np.outer(N0 @ w, M0 @ mz) + np.outer(N0 @ w, N0 @ w)
        Sn += sum(s2 * Mi @ S @ Mi.T for Mi, s2 in zip(Ms, var))  # N_i = 0: the terms perturb A only
        mz, S, xr = M0 @ mz + N0 @ w, Sn, Ar @ xr + Br @ w
    return np.array(rbar), np.array(rvar), np.array(rref)


def inputs(kw, kdf, rng):
    """Impulses at k = 0 in every channel, then random sequences (Gaussian, and Gaussian in d, f only)."""
    out = [np.eye(kw)[[j]].repeat(STEPS, 0) * (np.arange(STEPS) == 0)[:, None] for j in range(kw)]
    out += [rng.standard_normal((STEPS, kw)) for _ in range(3)]
    out += [np.hstack([np.zeros((STEPS, kw - kdf)), rng.standard_normal((STEPS, kdf))]) for _ in range(2)]
    return out


@pytest.mark.slow
@pytest.mark.parametrize("method", ["stochastic-refmodel", "stochastic-refmodel-alt"])
def test_exported_certificate_is_the_designs_and_holds(method):
    d, _, o, e = designed(method)
    cert, checks = e["certificate"], o.result.checks
    assert cert is not None and cert["gamma_dr"] is None and cert["uncertainty"] == "stochastic"
    assert cert["kind"].startswith("mean-square") and "not an H∞ bound" in cert["kind"]
    assert "white" in cert["covers"] and "time-varying" in cert["covers"] and cert["uncertified"] == []
    assert cert["postfilter_collapse"] is False and e["scaling"]["factor"] == 1.0
    b = cert["bounds"]
    names = ("alpha1", "alpha2", "gamma1", "gamma2") if method == "stochastic-refmodel" else ("alpha", "gamma")
    for k in names:
        assert b[k] == pytest.approx(checks[k], rel=1e-12), k
    sysc = composed(d, e)
    ku, kd, kf = 1, 2, 2
    kw = ku + kd + kf
    worst = np.zeros(2)
    for W in inputs(kw, kd + kf, np.random.default_rng(5)):
        rbar, rvar, rref = moments(sysc, W)
        mean_err = np.sum((rbar - rref) ** 2, axis=1)
        w2, df2 = np.sum(W ** 2, axis=1), np.sum(W[:, ku:] ** 2, axis=1)
        if method == "stochastic-refmodel":
            past_w = np.concatenate([[0.0], np.cumsum(w2)[:-1]])
            past_df = np.concatenate([[0.0], np.cumsum(df2)[:-1]])
            mean_rhs = b["mean_factor"] * (b["alpha1"] ** 2 * past_df + b["alpha2"] ** 2 * df2)
            var_rhs = b["variance_factor"] * (b["gamma1"] ** 2 * past_w + b["gamma2"] ** 2 * w2)
        else:
            mean_err, rvar = np.cumsum(mean_err), np.cumsum(rvar)
            mean_rhs, var_rhs = b["alpha"] ** 2 * np.cumsum(df2), b["gamma"] ** 2 * np.cumsum(w2)
        assert np.all(mean_err <= mean_rhs * (1 + RTOL) + 1e-12), (method, np.max(mean_err - mean_rhs))
        assert np.all(rvar <= var_rhs * (1 + RTOL) + 1e-12), (method, np.max(rvar - var_rhs))
        for i, (lhs, rhs) in enumerate(((mean_err, mean_rhs), (rvar, var_rhs))):
            seen = rhs > 1e-9
            worst[i] = max(worst[i], np.max(lhs[seen] / rhs[seen], initial=0.0))
    # measured: the bounds are loose (mean ≤ 1.2e-3, variance ≤ 4.5e-5 of their right-hand sides; alt 6.9e-3, 1.5e-4),
    # but not of vanishing quantities
    assert np.all(worst > 1e-7), (method, worst)
    if method == "stochastic-refmodel-alt":  # α bounds the H∞ norm of the mean error system [d; f] → r̄ − r_ref
        M0, _, N0, H0, _, J0, _, (Ar, Br, Cr, Dr) = sysc
        nz, nr = M0.shape[0], Ar.shape[0]
        A = np.block([[M0, np.zeros((nz, nr))], [np.zeros((nr, nz)), Ar]])
        B, C, D = np.vstack([N0, Br])[:, ku:], np.hstack([H0, -Cr]), (J0 - Dr)[:, ku:]
        peak = max(np.linalg.norm(C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D, 2)
                   for z in np.exp(1j * np.linspace(0, np.pi, 4000)))
        assert peak <= b["alpha"] * (1 + RTOL), (peak, b["alpha"])  # measured 0.41 against α = 3.05


@pytest.mark.slow
def test_the_exact_moments_agree_with_a_monte_carlo():
    d, _, _, e = designed("stochastic-refmodel")
    M0, Ms, N0, H0, _, J0, var, _ = sysc = composed(d, e)
    rng = np.random.default_rng(11)
    W = rng.standard_normal((STEPS, N0.shape[1]))
    rbar, rvar, _ = moments(sysc, W)
    runs = 20000
    z = np.zeros((runs, M0.shape[0]))
    emp, se = [], []
    for w in W:
        r = z @ H0.T + J0 @ w
        dev = np.sum((r - rbar[len(emp)]) ** 2, axis=1)
        emp.append(dev.mean())
        se.append(dev.std() / np.sqrt(runs))
        p = rng.standard_normal((runs, len(var))) * np.sqrt(var)
        z = z @ M0.T + np.einsum("ri,ijk,rk->rj", p, np.array(Ms), z) + N0 @ w
    emp, se = np.array(emp), np.array(se)
    assert np.all(np.abs(emp - rvar) <= 6 * se + 1e-12), np.max(np.abs(emp - rvar) / np.maximum(se, 1e-300))
