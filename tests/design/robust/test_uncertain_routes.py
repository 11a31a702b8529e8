"""The uncertain-plant routes as a user brings them (Ding 2008, Ch. 8 with Sec. 3.6 for the declared loop, Sec. 11.3
for thresholds over the uncertainty): seeded random specs, given as the dicts a YAML file parses to, with a
polytope, a norm-bounded Δ, white parameters or a set of LTI models (``multimodel``: own coordinates, another state
dimension, weights, a nominal index), open or closed by a static or dynamic output feedback, continuous and
discrete.

Every promise is checked from the raw arrays of the spec and of ``fdi export --json`` (``fdi_cli.api.exported``):

* the certified d → r gain γ bounds the gain of the exported generator composed here (numpy) with every vertex and
  ``scaled(200)`` sampled plants, to γ (1 + 1e-6). The gain is the larger of this file's own peak search (a dense
  frequency grid, then a bounded scalar refinement around the five largest grid values: a lower bound of the H∞
  norm) and, on the three plants with the largest own gains, the project's ``numerics.norms.hinf_norm``;
* FAR and FDR over the models / sampled plants: a Monte Carlo run here (own loop, own ZOH, own signals of the
  documented distributions, the pipeline's threshold) agrees with the pipeline's rates within binomial noise: two
  estimates p1 (n1 runs), p2 (n2 runs) agree when |p1 − p2| ≤ 4 √(p̄ (1 − p̄) (1/n1 + 1/n2)) + 2 / min(n1, n2);
  the threshold covers the FAR it claims when the FAR measured here (under the declared model probabilities) is
  ≤ the upper end of the threshold's 99 % FAR interval + 4 σ of the own estimate + 1/n; a verdict "detected" over the sampled plants is checked against the own FDR and FAR
  (:func:`_verdict_consistent`);
* every route ends in a result or an FdiError subclass, and the CLI exit codes are the documented ones.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from budget import scaled
from scipy.linalg import expm, solve_continuous_lyapunov, solve_discrete_lyapunov
from scipy.optimize import minimize_scalar

from fdi_cli.api import exported, load_spec
from fdi_cli.errors import FdiError
from fdi_cli.numerics.norms import hinf_norm
from fdi_cli.numerics.stability import is_stable
from fdi_cli.numerics.statespace import SS
from fdi_cli.pipeline import design_one

SMALL = {"n": 3, "m": 2, "ku": 1, "kd": 2}
RTOL = 1e-6


# ---- seeded specs, as parsed YAML ------------------------------------------------------------------------------

def _stable(rng, n, discrete):
    M = rng.standard_normal((n, n))
    if discrete:
        return 0.8 * M / max(abs(np.linalg.eigvals(M)))
    return M - (max(np.linalg.eigvals(M).real) + rng.uniform(0.5, 1.5)) * np.eye(n)


def plant_spec(seed, n=3, m=2, ku=1, kd=2, domain="continuous", controller=True, sensor_faults=False,
               amplitude=0.0):
    """(spec dict, rng, (A, B, C, K, A_cl)): an open-loop unstable plant stabilised by u = K y + w (``controller``),
    else a stable open loop; faults f_s (sensor y1) and f_a (actuator u1), or two sensor faults."""
    rng = np.random.default_rng(seed)
    disc = domain == "discrete"
    for _ in range(200):
        Acl = _stable(rng, n, disc)
        B, C, K = rng.standard_normal((n, ku)), rng.standard_normal((m, n)), rng.standard_normal((ku, m))
        K *= (0.6 if disc else 2.0) / np.linalg.norm(B @ K @ C, 2)
        A = Acl - B @ K @ C if controller else Acl
        ev = np.linalg.eigvals(A)
        if not controller or (max(abs(ev)) > 1.02 if disc else max(ev.real) > 0.05):
            break
    Ed, Fd = rng.standard_normal((n, kd)), 0.3 * rng.standard_normal((m, kd))
    faults = ([{"name": "fs", "kind": "sensor", "output": "y1"}, {"name": "fa", "kind": "sensor", "output": "y2"}]
              if sensor_faults else
              [{"name": "fs", "kind": "sensor", "output": "y1"}, {"name": "fa", "kind": "actuator", "input": "u1"}])
    d = {"fdi": 1, "name": f"qa_{seed}_{domain}",
         "plant": {"domain": domain, "ts": 0.1, "A": A.tolist(), "B": B.tolist(), "C": C.tolist(),
                   "D": np.zeros((m, ku)).tolist()},
         "disturbances": [{"name": "d", "B": Ed.tolist(), "D": Fd.tolist(), "bound": {"l2": 1.0}}],
         "noise": {"measurement": {"covariance": (0.01 * np.eye(m)).tolist()}},
         "faults": faults,
         "evaluation": {"function": "rms", "window": 2.0,
                        "threshold": {"method": "simulation", "far": 0.05, "options": {"plants": "sampled"}}},
         "simulation": {"duration": 10.0, "input": {"kind": "sine", "amplitude": [amplitude] * ku, "frequency": 0.2},
                        "runs": 100, "seed": 3,
                        "scenarios": [{"name": "s_big", "fault": "fs", "shape": "step", "start": 5.0, "magnitude": 2.0},
                                      {"name": "a_big", "fault": "fa", "shape": "step", "start": 5.0, "magnitude": 2.0},
                                      {"name": "s_tiny", "fault": "fs", "shape": "step", "start": 5.0,
                                       "magnitude": 1e-3}]}}
    if controller == "dynamic":  # u = K y + C_c x_c + w, x_c⁺ = a x_c + B_c y: a small dynamic part on K
        Bc, Cc = 0.2 * rng.standard_normal((1, m)), 0.2 * rng.standard_normal((ku, 1))
        a = 0.5 if disc else -2.0
        Acl = np.block([[Acl, B @ Cc], [Bc @ C, a * np.eye(1)]])
        assert is_stable(np.linalg.eigvals(Acl), disc)
        d["controller"] = {"feedback": "positive", "A": [[a]], "B": Bc.tolist(), "C": Cc.tolist(), "D": K.tolist()}
    elif controller:
        d["controller"] = {"feedback": "positive", "D": K.tolist()}
    return d, rng, (A, B, C, K, Acl)


def _radius(Acl, disc):
    """1 / (2‖P‖) of the loop's Lyapunov matrix (a perturbation below it keeps the loop stable)."""
    n = Acl.shape[0]
    if disc:
        P = solve_discrete_lyapunov(Acl.T, np.eye(n))
        return 1 / (2 * np.linalg.norm(P, 2) * (np.linalg.norm(Acl, 2) + 1))
    return 1 / (2 * np.linalg.norm(solve_continuous_lyapunov(Acl.T, -np.eye(n)), 2))


def _perturbation(rng, shape, r):
    dA = rng.standard_normal(shape)
    return dA * r / np.linalg.norm(dA, 2)


def polytopic_spec(seed, nv=3, size=0.5, **kw):
    d, rng, (A, _, _, _, Acl) = plant_spec(seed, **kw)
    r = size * _radius(Acl, kw.get("domain") == "discrete")
    d["uncertainty"] = {"polytopic": {"vertices": [{"A": (A + _perturbation(rng, A.shape, r)).tolist()}
                                                   for _ in range(nv)]}}
    return d


def norm_bounded_spec(seed, size=0.5, full=False, **kw):
    """Δ in A through E, G (``full``: also F, J, i.e. in C, E_d, F_d, and H in B, D for an open loop: with a
    controller's feedthrough, H D_c F makes the Δ loop algebraic), ‖E‖‖G‖ at ``size`` × the radius."""
    d, rng, (A, B, C, _, Acl) = plant_spec(seed, **kw)
    n, m, ku, kd = A.shape[0], C.shape[0], B.shape[1], kw.get("kd", 2)
    E, G = rng.standard_normal((n, 1)), rng.standard_normal((1, n))
    E *= size * _radius(Acl, kw.get("domain") == "discrete") / (np.linalg.norm(E) * np.linalg.norm(G))
    d["uncertainty"] = {"norm_bounded": {"E": E.tolist(), "G": G.tolist(), "bound": 1.0}}
    if full:
        d["uncertainty"]["norm_bounded"].update(F=(0.2 * rng.standard_normal((m, 1))).tolist(),
                                                H=(0.1 * rng.standard_normal((1, ku)) * (not kw.get("controller", True))
                                                   ).tolist(),
                                                J=(0.5 * rng.standard_normal((1, kd))).tolist())
    return d


def stochastic_spec(seed, size=0.3, **kw):
    d, rng, (A, _, _, _, Acl) = plant_spec(seed, domain="discrete", **kw)
    r = size * _radius(Acl, True)
    d["uncertainty"] = {"stochastic": {"terms": [{"A": _perturbation(rng, A.shape, r).tolist(), "variance": 1.0}
                                                 for _ in range(2)]}}
    return d


def multimodel_spec(seed, count=5, size=0.5, last_weight=2.0, **kw):
    """``count`` models A + δA_i: every second one in random coordinates x = T z, the last with one more (stable,
    unobserved, u-driven) state; weights 1, …, 1, ``last_weight``; nominal model 0."""
    d, rng, (A, B, C, _, Acl) = plant_spec(seed, **kw)
    n, m = A.shape[0], C.shape[0]
    disc = kw.get("domain") == "discrete"
    r = size * _radius(Acl, disc)
    Ed, Fd = np.array(d["disturbances"][0]["B"]), np.array(d["disturbances"][0]["D"])
    models = []
    for i in range(count):
        Ai, Bi, Ci, Edi, Efi = A + _perturbation(rng, A.shape, r), B, C, Ed, B[:, :1]
        if i % 2:
            T = rng.standard_normal((n, n)) + 3 * np.eye(n)
            Ti = np.linalg.inv(T)
            Ai, Bi, Ci, Edi, Efi = Ti @ Ai @ T, Ti @ Bi, Ci @ T, Ti @ Edi, Ti @ Efi
        if i == count - 1:
            Ai = np.block([[Ai, np.zeros((n, 1))], [np.zeros((1, n)), (0.5 if disc else -2.0) * np.eye(1)]])
            Bi, Ci = np.vstack([Bi, np.ones((1, B.shape[1]))]), np.hstack([Ci, np.zeros((m, 1))])
            Edi, Efi = np.vstack([Edi, np.zeros((1, Ed.shape[1]))]), np.vstack([Efi, np.ones((1, 1))])
        mo = {"A": Ai, "B": Bi, "C": Ci, "Ed": Edi, "Fd": Fd, "Ef": np.hstack([np.zeros((Ai.shape[0], 1)), Efi]),
              "Ff": np.array([[1.0, 0.0], [0.0, 0.0]])}
        models.append({k: np.asarray(v).tolist() for k, v in mo.items()})
    d["uncertainty"] = {"multimodel": {"models": models, "weights": [1.0] * (count - 1) + [last_weight],
                                       "nominal": 0}}
    return d


# ---- independent composition and gains ---------------------------------------------------------------------

def plants_of(d, rng, count, alpha=0.5):
    """(A, B, C, D, E_d, F_d, E_f, F_f) of every vertex / model and ``count`` sampled plants, from the raw spec dict
    (a polytope: Dirichlet(``alpha``) combinations; a norm-bounded Δ: [A B E_d; C D F_d] + [E; F] Δ [G H J] with uniform
    entries scaled to σ_max = bound on every second sample, inside the ball on the others)."""
    A, B, C, D = (np.array(d["plant"][k]) for k in "ABCD")
    Ed, Fd = np.array(d["disturbances"][0]["B"]), np.array(d["disturbances"][0]["D"])
    n, m, ku, kd = A.shape[0], C.shape[0], B.shape[1], Ed.shape[1]
    Ef = np.hstack([np.zeros((n, 1)), B[:, :1]]) if d["faults"][1]["kind"] == "actuator" else np.zeros((n, 2))
    Ff = np.array([[1.0, 0.0], [0.0, 0.0]]) if d["faults"][1]["kind"] == "actuator" else np.eye(2)
    u = d["uncertainty"]
    if "polytopic" in u:
        V = [np.array(v["A"]) for v in u["polytopic"]["vertices"]]
        mats = V + [sum(w * Av for w, Av in zip(rng.dirichlet(alpha * np.ones(len(V))), V)) for _ in range(count)]
        return [(Av, B, C, D, Ed, Fd, Ef, Ff) for Av in mats]
    if "norm_bounded" in u:
        nb = u["norm_bounded"]
        E = np.array(nb["E"]).reshape(n, -1)
        q = E.shape[1]
        get = lambda k, cols: np.array(nb[k], float).reshape(-1, cols) if k in nb else None  # noqa: E731
        F = get("F", q) if "F" in nb else np.zeros((m, q))
        G, H, J = get("G", n), get("H", ku), get("J", kd)
        p = next(x.shape[0] for x in (G, H, J) if x is not None)
        G, H, J = (np.zeros((p, c)) if x is None else x for x, c in ((G, n), (H, ku), (J, kd)))
        out = []
        for i in range(count):
            De = rng.uniform(-1, 1, (q, p))
            De *= nb["bound"] * (1 if i % 2 == 0 else rng.uniform()) / np.linalg.norm(De, 2)
            out.append((A + E @ De @ G, B + E @ De @ H, C + F @ De @ G, D + F @ De @ H, Ed + E @ De @ J,
                        Fd + F @ De @ J, Ef, Ff))
        return out
    return [tuple(np.array(mo[k]) if k in mo else np.zeros((m, ku)) for k in ("A", "B", "C", "D", "Ed", "Fd", "Ef",
                                                                            "Ff"))
            for mo in u["multimodel"]["models"]]


def controller_of(d, ku, m):
    """(A_c, B_c, C_c, D_c, B_w, D_w) of the spec's controller in positive feedback (u = C_c x_c + D_c y + D_w w);
    open loop: u = w."""
    c = d.get("controller")
    if c is None:
        return np.zeros((0, 0)), np.zeros((0, m)), np.zeros((ku, 0)), np.zeros((ku, m)), np.zeros((0, ku)), np.eye(ku)
    Ac = np.array(c["A"], float) if "A" in c else np.zeros((0, 0))
    nc = Ac.shape[0]
    get = lambda k, shape: np.array(c[k], float).reshape(shape) if k in c else np.zeros(shape)  # noqa: E731
    return (Ac, get("B", (nc, m)), get("C", (ku, nc)), get("D", (ku, m)), get("Bw", (nc, ku)),
            np.array(c["Dw"], float) if "Dw" in c else np.eye(ku))


def loop_with_generator(pv, ctrl, g, with_w=False):
    """(A, B, C, D) of [d, v, f] → r (v: measurement noise; with ``with_w`` [w, d, v, f]): the plant
    x⁺ = A x + B u + E e, y = C x + D u + W e (e = [d; v; f]) under the controller ``ctrl`` (:func:`controller_of`),
    the exported generator fed with [u; y]; the algebraic loop u = (I − D_c D)⁻¹ (…) solved."""
    A, B, C, D, Ed, Fd, Ef, Ff = pv
    Ac, Bc, Cc, Dc, Bw, Dw = ctrl
    Ag, Bg, Cg, Dg = (np.array(g[k], float) for k in "ABCD")
    Ag, Bg = Ag.reshape(len(g["A"]), -1), Bg.reshape(len(g["A"]), -1)
    n, nc, ng, m, ku = A.shape[0], Ac.shape[0], Ag.shape[0], C.shape[0], B.shape[1]
    W = np.hstack([Fd, np.eye(m), Ff])
    Ein = np.hstack([Ed, np.zeros((n, m)), Ef])
    Z = np.linalg.inv(np.eye(ku) - Dc @ D)
    Ux, Ue, Uw = Z @ np.hstack([Dc @ C, Cc, np.zeros((ku, ng))]), Z @ Dc @ W, Z @ Dw
    Yx, Ye, Yw = np.hstack([C, np.zeros((m, nc + ng))]) + D @ Ux, W + D @ Ue, D @ Uw
    blk = lambda *M: np.hstack(M)  # noqa: E731
    Af = np.vstack([blk(A, np.zeros((n, nc + ng))) + B @ Ux, blk(np.zeros((nc, n)), Ac, np.zeros((nc, ng))) + Bc @ Yx,
                    blk(np.zeros((ng, n + nc)), Ag) + Bg @ np.vstack([Ux, Yx])])
    Be = np.vstack([B @ Ue + Ein, Bc @ Ye, Bg @ np.vstack([Ue, Ye])])
    Bwf = np.vstack([B @ Uw, Bc @ Yw + Bw, Bg @ np.vstack([Uw, Yw])])
    Cf = blk(np.zeros((Cg.shape[0], n + nc)), Cg) + Dg @ np.vstack([Ux, Yx])
    De, Dwf = Dg @ np.vstack([Ue, Ye]), Dg @ np.vstack([Uw, Yw])
    if with_w:
        return Af, np.hstack([Bwf, Be]), Cf, np.hstack([Dwf, De])
    return Af, Be, Cf, De


def _sigma(A, B, C, D, z):
    """σ_max of C (zI − A)⁻¹ B + D at every point of ``z`` (batched)."""
    n = A.shape[0]
    X = np.linalg.solve(z[:, None, None] * np.eye(n)[None] - A[None], np.broadcast_to(B, (z.size,) + B.shape))
    return np.linalg.norm(C[None] @ X + D[None], 2, axis=(1, 2))


def own_hinf(A, B, C, D, discrete, points=600):
    """Peak gain: dense grid (the unit circle, or log-spaced frequencies scaled by the largest |eigenvalue|), then
    a bounded scalar refinement between the neighbours of the 5 largest grid values; a lower bound of ‖·‖∞."""
    if discrete:
        x = np.linspace(0.0, np.pi, points)
        pt = lambda t: np.exp(1j * np.atleast_1d(t))  # noqa: E731
    else:
        x = np.r_[0.0, np.logspace(-4, 3, points) * max(1.0, np.max(np.abs(np.linalg.eigvals(A))))]
        pt = lambda t: 1j * np.atleast_1d(t)  # noqa: E731
    g = _sigma(A, B, C, D, pt(x))
    best = float(g.max())
    for i in np.argsort(g)[-5:]:
        lo, hi = x[max(i - 1, 0)], x[min(i + 1, x.size - 1)]
        r = minimize_scalar(lambda t: -_sigma(A, B, C, D, pt(t))[0], bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-10 * max(1.0, hi)})
        best = max(best, -float(r.fun))
    return best


def composed_dr_gains(d, e, count):
    """[(stable, ‖d → r‖∞)] of the exported generator ``e`` over the vertices / models and ``count`` samples."""
    disc = d["plant"]["domain"] == "discrete"
    kd = np.array(d["disturbances"][0]["B"]).shape[1]
    out = []
    for pv in plants_of(d, np.random.default_rng(0), count):
        Af, Bf, Cf, Df = loop_with_generator(pv, controller_of(d, pv[1].shape[1], pv[2].shape[0]), e)
        Bd, Dd = Bf[:, :kd], Df[:, :kd]
        if not is_stable(np.linalg.eigvals(Af), disc):
            out.append((False, np.inf, None))
            continue
        out.append((True, own_hinf(Af, Bd, Cf, Dd, disc), (Af, Bd, Cf, Dd)))
    for i in sorted(range(len(out)), key=lambda j: -out[j][1])[:3]:  # the project's norm on the 3 largest
        sys = SS(*out[i][2], d["plant"]["ts"] if disc else None)
        out[i] = (True, max(out[i][1], hinf_norm(sys)), None)
    return [(ok, g) for ok, g, *_ in out]


def design_and_export(d, method, options=None):
    s = load_spec(d)
    o = design_one(s, s.designs[0], method, options or {})
    return s, o, exported(s, o)


@cache
def designed(case: str):
    """(spec dict, spec, outcome, export) of a case of :data:`CERTIFIED` or :data:`COLLAPSE_CASES`, built once and
    shared (read only) by the tests that check different things of it."""
    _, build, method, options = next(c for c in CERTIFIED + COLLAPSE_CASES if c[0] == case)
    d = build()
    return (d,) + design_and_export(d, method, options)


# ---- (a) certified γ against the composed gains ----------------------------------------------------------

CERTIFIED = [
    ("polytope, closed loop, continuous", lambda: polytopic_spec(11, **SMALL), "refmodel-polytopic",
     {"lyapunov": "common", "time_limit": 3600}),
    ("norm-bounded, closed loop, continuous", lambda: norm_bounded_spec(13, **SMALL), "refmodel-normbounded", {}),
    ("norm-bounded, closed loop, discrete", lambda: norm_bounded_spec(14, domain="discrete", **SMALL),
     "uncertainty-as-disturbance", {}),
    ("norm-bounded in every matrix, dynamic controller, continuous",
     lambda: norm_bounded_spec(16, full=True, controller="dynamic", **SMALL), "refmodel-normbounded", {}),
    ("norm-bounded in every matrix, open loop, discrete",
     lambda: norm_bounded_spec(18, full=True, controller=False, domain="discrete", **SMALL), "refmodel-normbounded", {}),
    ("polytope, dynamic controller, discrete", lambda: polytopic_spec(17, domain="discrete", controller="dynamic",
                                                                      **SMALL),
     "refmodel-polytopic", {"lyapunov": "common", "time_limit": 3600}),
    ("polytope, open loop, continuous, sensor faults", lambda: polytopic_spec(15, controller=False,
                                                                             sensor_faults=True, **SMALL),
     "hminus-hinf-polytopic", {"gamma": 30.0}),
]


@pytest.mark.slow
@pytest.mark.parametrize("case,build,method,options", CERTIFIED, ids=[c[0] for c in CERTIFIED])
def test_certified_gamma_bounds_the_exported_generator_on_every_plant(case, build, method, options):
    d, _, o, e = designed(case)
    cert = e["certificate"]
    assert cert is not None and cert["gamma_dr"] is not None, case
    assert cert["loop"].startswith("closed") == ("controller" in d)
    gains = composed_dr_gains(d, e, scaled(200, 20))
    assert all(ok for ok, _ in gains), f"{case}: the generator is unstable on a loop"
    worst = max(g for _, g in gains)
    assert worst <= cert["gamma_dr"] * (1 + RTOL), f"{case}: composed {worst:.9g} > certified {cert['gamma_dr']:.9g}"
    assert cert["postfilter_collapse"] in (False, True), f"{case}: the post-filter collapse is not reported"


# ---- (b), (c) FAR and FDR over the models: an own Monte Carlo --------------------------------------------------

def _rms(A, B, C, D, U, nw):
    """J = rms of r over the trailing ``nw`` samples (zero-padded start) of x⁺ = A x + B u, r = C x + D u, x0 = 0,
    for the inputs U (runs, N, k)."""
    runs, N = U.shape[:2]
    x, r2 = np.zeros((runs, A.shape[0])), np.zeros((runs, N))
    for k in range(N):
        r2[:, k] = ((x @ C.T + U[:, k] @ D.T) ** 2).sum(axis=1)
        x = x @ A.T + U[:, k] @ B.T
    c = np.cumsum(r2, axis=1)
    c[:, nw:] -= c[:, :-nw].copy()
    return np.sqrt(np.maximum(c, 0) / nw)


def own_monte_carlo(d, e, threshold, runs, seed, plants=None):
    """Alarms of ``runs`` runs per model (fault-free and every scenario, the same signals), simulated here: the loop
    of :func:`loop_with_generator` discretised by ZOH at ts (continuous plants; the signals are held over a
    sample), w the spec's sine sampled, d piecewise-constant uniform levels held N // 50 samples scaled to
    ‖d‖₂ = bound (energy Σ |d_k|² ts, continuous, or Σ |d_k|², discrete), v ~ N(0, Σ_v), x0 = 0; J the rms of r over
    the trailing window, an alarm J > threshold. ``plants``: those of :func:`plants_of` (default its vertices /
    models). Returns {"far": [per plant], "fdr": {scenario: [per plant]}}."""
    sim, pl = d["simulation"], d["plant"]
    ts, disc = pl["ts"], pl["domain"] == "discrete"
    t = np.arange(int(np.floor(sim["duration"] / ts + 1e-9)) + 1) * ts
    N, nw = t.size, int(round(d["evaluation"]["window"] / ts))
    cov = np.array(d["noise"]["measurement"]["covariance"])
    rng = np.random.default_rng(seed)
    out = {"far": [], "fdr": {sc["name"]: [] for sc in sim["scenarios"]}}
    names = [f["name"] for f in d["faults"]]
    for pv in plants_of(d, rng, 0) if plants is None else plants:
        ku, kd, m = pv[1].shape[1], pv[4].shape[1], pv[2].shape[0]
        A, B, C, Dm = loop_with_generator(pv, controller_of(d, ku, m), e, with_w=True)
        if not disc:
            n, k = A.shape[0], B.shape[1]
            Phi = expm(np.block([[A, B], [np.zeros((k, n + k))]]) * ts)
            A, B = Phi[:n, :n], Phi[:n, n:]
        w = np.broadcast_to(np.array(sim["input"]["amplitude"])[None, :] * np.sin(2 * np.pi * sim["input"]["frequency"]
                                                                                 * t)[:, None], (runs, N, ku))
        hold = max(1, N // 50)
        lev = np.repeat(rng.uniform(-1, 1, (runs, -(-N // hold), kd)), hold, axis=1)[:, :N]
        dsig = lev / np.sqrt((lev ** 2).sum(axis=(1, 2)) * (1.0 if disc else ts))[:, None, None]
        v = rng.standard_normal((runs, N, m)) @ np.linalg.cholesky(cov).T
        base = np.concatenate([w, dsig, v, np.zeros((runs, N, 2))], axis=2)

        out["far"].append(float((_rms(A, B, C, Dm, base, nw) > threshold).any(axis=1).mean()))
        for sc in sim["scenarios"]:
            U = base.copy()
            k0 = int(np.searchsorted(t, sc["start"] - 1e-12))
            U[:, k0:, ku + kd + m + names.index(sc["fault"])] = sc["magnitude"]
            al = _rms(A, B, C, Dm, U, nw) > threshold
            counted = ~al[:, k0 - 1]
            out["fdr"][sc["name"]].append(float(al[counted, k0:].any(axis=1).mean()) if counted.any() else np.nan)
    return out


def _agree(p1, n1, p2, n2):
    """|p1 − p2| within binomial noise: 4 √(p̄ (1 − p̄) (1/n1 + 1/n2)) + 2 / min(n1, n2)."""
    p = (p1 * n1 + p2 * n2) / (n1 + n2)
    return abs(p1 - p2) <= 4 * np.sqrt(p * (1 - p) * (1 / n1 + 1 / n2)) + 2 / min(n1, n2)


def _verdict_consistent(fdr, far, n, n_pipe, verdict):
    """The pipeline's verdict (from its ``n_pipe`` runs) against the own rates (``n`` runs): "detected" when the own
    FDR exceeds the own FAR by more than the pipeline's runs can miss (4 σ of a difference of two rates over
    ``n_pipe`` runs each, + 2 / n_pipe), not "detected" when the own FDR is at the own FAR (+ 2 / n)."""
    p = (fdr + far) / 2
    if fdr - far > 4 * np.sqrt(p * (1 - p) * 2 / n_pipe) + 2 / n_pipe:
        return verdict == "detected"
    if fdr <= far + 2 / n:
        return verdict != "detected"
    return True


def _fdr_agrees(mine, un, n):
    """The pipeline's pooled FDR over its sampled plants and its verdict against the own Monte Carlo's (``n`` runs,
    equally many per plant): the rates agree within binomial noise, the verdict by :func:`_verdict_consistent`."""
    far = float(np.mean(mine["far"]))
    for name, sc in un["scenarios"].items():
        fdr = float(np.nanmean(mine["fdr"][name]))
        assert _agree(fdr, n, sc["fdr"], sc["runs_counted"]), (name, fdr, sc["fdr"])
        assert _verdict_consistent(fdr, far, n, sc["runs_counted"], un["verdict"][name]["pooled_verdict"]), \
            (name, fdr, far)
        if un["verdict"][name]["verdict"] == "detected":  # over the plants: only when the pooled runs show it too
            assert un["verdict"][name]["pooled_verdict"] == "detected", (name, un["verdict"][name])


MODEL_SETS = [
    ("models, closed loop, continuous", lambda: multimodel_spec(31, amplitude=1.0, **SMALL)),
    ("models, closed loop, discrete", lambda: multimodel_spec(32, domain="discrete", amplitude=1.0, **SMALL)),
    ("models, dynamic controller, discrete", lambda: multimodel_spec(33, domain="discrete", controller="dynamic",
                                                                     amplitude=1.0, **SMALL)),
]


@pytest.mark.slow
@pytest.mark.parametrize("case,build", MODEL_SETS, ids=[c[0] for c in MODEL_SETS])
def test_far_and_fdr_over_the_models_agree_with_an_own_monte_carlo(case, build):
    """The nominal unified design with a simulation threshold over the models (the route the Ch. 8 refusal
    names): the pipeline's FAR and per-scenario FDR on the models (pooled and per model: min, median) agree with an
    own Monte Carlo, the threshold covers its FAR target on the models, and a scenario is called detected over the
    uncertainty when the own runs show it above the false alarms on the models by more than the pipeline's runs can
    miss, and not when they show it at the false-alarm level (:func:`_verdict_consistent`)."""
    from fdi_cli.assessment import assess

    d = build()
    s, o, e = design_and_export(d, "unified")
    th, a, _ = assess(s, o)
    un = a["uncertainty"]
    assert un["plants"] == un["models_simulated"] == 5
    w = np.array(d["uncertainty"]["multimodel"]["weights"])
    w = w / w.sum()
    per_model_pipe = np.floor(un["runs"] * w)  # the pipeline runs each model in proportion to its weight
    runs = scaled(200, 60)
    n = 5 * runs
    mine = own_monte_carlo(d, e, th["value"], runs, seed=7)
    far_mine = float(w @ mine["far"])  # the FAR under the declared probabilities
    assert _agree(far_mine, n, un["far"], un["runs"]), (case, far_mine, un["far"])
    sigma = np.sqrt(np.sum(w ** 2 * np.array(mine["far"]) * (1 - np.array(mine["far"])) / runs))
    assert far_mine <= th["far_interval_99"][1] + 4 * sigma + 1 / runs, (case, far_mine, th["far_interval_99"])
    for name, sc in un["scenarios"].items():
        per = np.array(mine["fdr"][name])
        assert _agree(float(w @ per), n, sc["fdr"], sc["runs_counted"]), (case, name, w @ per, sc["fdr"])
        worst = int(np.argmin(per))
        assert _agree(float(per.min()), runs, sc["fdr_min"], int(per_model_pipe[worst])), (case, name, per, sc)
        assert _agree(float(np.median(per)), runs, sc["fdr_median"], int(per_model_pipe.min())), (case, name)
        verdict = un["verdict"][name]["pooled_verdict"]
        assert _verdict_consistent(float(w @ per), far_mine, n, sc["runs_counted"], verdict), (case, name, verdict)
        # over the models: "detected" only when every model's own FDR is not at the false-alarm level
        if un["verdict"][name]["verdict"] == "detected":
            assert all(fj > far_mine + 2 / runs for fj in per), (case, name, per, far_mine)
        if any(fj <= far_mine + 2 / runs for fj in per):
            assert un["verdict"][name]["verdict"] != "detected", (case, name, per, un["verdict"][name])


@pytest.mark.slow
def test_threshold_over_weighted_models_covers_its_far_under_the_declared_probabilities():
    """A model set with declared weights 1, 1, 1, 1, 8 (the last model the one with the most false alarms): the
    simulation threshold over the models (2000 fault-free runs) claims its FAR target with a 99 % interval; the FAR
    under the declared probabilities, Σ w_i FAR_i from an own Monte Carlo per model, is inside that interval's upper
    end (+ 4 σ of the own estimate). Before: the threshold runs were split equally over the models, so it held the
    unweighted mean (measured 0.050) while Σ w_i FAR_i was 0.113 against the interval's upper end 0.063."""
    from fdi_cli.assessment import assess

    d = multimodel_spec(31, amplitude=1.0, last_weight=8.0, **SMALL)
    d["evaluation"]["threshold"]["runs"] = 2000
    s, o, e = design_and_export(d, "unified")
    th, a, _ = assess(s, o)
    runs = scaled(1000, 400)
    far = np.array(own_monte_carlo(d, e, th["value"], runs, seed=5)["far"])
    w = np.array([1, 1, 1, 1, 8]) / 12
    weighted = float(w @ far)
    sigma = np.sqrt(np.sum(w ** 2 * far * (1 - far) / runs))
    assert weighted <= th["far_interval_99"][1] + 4 * sigma + 1 / runs, (weighted, th["far_interval_99"], far)
    assert a["uncertainty"]["far_weighted"] == pytest.approx(float(w @ a["far_uncertain"]["far_per_plant"]["per_plant"]))


# ---- (d) the post-filter collapse is reported ----------------------------------------------------------------

COLLAPSE_CASES = [c for c in CERTIFIED if c[2] in ("refmodel-normbounded", "uncertainty-as-disturbance")] + [
    ("white parameters, open loop, discrete", lambda: stochastic_spec(23, controller=False, **SMALL),
     "stochastic-refmodel", {}),
    ("white parameters, open loop, discrete, alt", lambda: stochastic_spec(23, controller=False, **SMALL),
     "stochastic-refmodel-alt", {}),
]


@pytest.mark.slow
@pytest.mark.parametrize("case,build,method,options", COLLAPSE_CASES, ids=[c[0] for c in COLLAPSE_CASES])
def test_every_ch8_design_reports_the_postfilter_collapse(case, build, method, options):
    """The design reports ``postfilter_collapse`` (a bool) in its checks, consistent with ‖V‖₂ / ‖V_opt‖₂ recomputed
    from the exported matrices (collapsed below 1e-3); and the detector the designs share flags the same generator
    with its post-filter and output scaled by 1e-6 against the design's reference post-filter."""
    from dataclasses import replace as dc_replace

    from fdi_cli.design.robust.certificates import postfilter_collapse
    from fdi_cli.numerics.defaults import defaults

    _, s, o, e = designed(case)
    flag = o.result.checks.get("postfilter_collapse")
    assert flag in (False, True), f"{case}: not reported"
    mats = e["matrices"]
    if "V" in mats and "V_opt" in mats:
        ratio = np.linalg.norm(np.array(mats["V"]), 2) / np.linalg.norm(np.array(mats["V_opt"]), 2)
        assert (ratio < defaults["collapse_rtol"]) <= flag, (case, ratio)
        g = o.result.generator.system
        small = dc_replace(g, C=1e-6 * g.C, D=1e-6 * g.D)
        checks, why = postfilter_collapse(s.plant, small, 1e-6 * np.array(mats["V"]), np.array(mats["V_opt"]))
        assert checks["postfilter_collapse"] and "collapsed" in why


# ---- (e) every route ends in a result or an FdiError; CLI exit codes -------------------------------------------

ROUTE_SPECS = {
    "polytope, closed, continuous": lambda: polytopic_spec(51, **SMALL),
    "polytope, open, discrete": lambda: polytopic_spec(52, domain="discrete", controller=False, **SMALL),
    "norm-bounded, closed, continuous": lambda: norm_bounded_spec(53, **SMALL),
    "white parameters, closed, discrete": lambda: stochastic_spec(54, **SMALL),
    "models, closed, continuous": lambda: multimodel_spec(55, **SMALL),
    "models, open, discrete": lambda: multimodel_spec(56, domain="discrete", controller=False, **SMALL),
}


@pytest.mark.parametrize("case", list(ROUTE_SPECS))
def test_every_ch8_route_refuses_by_name_or_applies(case):
    """Every Ch. 8 method on every spec: ``applies`` names the failed condition, and then the design raises an
    FdiError subclass (exit 3, MethodNotApplicable) — never another exception; the applicable routes are designed
    in the tests above. hminus-hinf-polytopic without γ runs its default γ search: a design, or a refusal (exit 3)
    that names γ."""
    from fdi_cli.design.registry import all_methods, get_method
    from fdi_cli.errors import MethodNotApplicable

    s = load_spec(ROUTE_SPECS[case]())
    for m in (m for m in all_methods() if m.chapter == 8):
        why = m.applies(s.plant)
        if why is None:
            if m.name == "hminus-hinf-polytopic":  # without γ: its default γ search designs or refuses by name
                try:
                    design_one(s, s.designs[0], m.name)
                except FdiError as exc:
                    assert exc.exit_code == 3 and "γ" in str(exc), (case, exc)
            continue
        with pytest.raises(FdiError) as exc:
            get_method(m.name).design(s.plant, {})
        assert isinstance(exc.value, MethodNotApplicable) and exc.value.exit_code == 3, (case, m.name, exc.value)


def test_cli_exit_codes_and_export_certificate(tmp_path):
    """As a user runs it, from YAML files: a model set refused by a Ch. 8 method (exit 3, the named route in the
    message), a malformed model set (exit 2, its YAML path), and `fdi export --json` of a certified design carrying
    its certificate (exit 0), γ the one the design reports."""
    import json

    import yaml
    from click.testing import CliRunner

    from fdi_cli.cli import main

    def write(name, d):
        p = tmp_path / f"{name}.yaml"
        p.write_text(yaml.safe_dump(d))
        return str(p)

    mm = write("mm", multimodel_spec(55, **SMALL))
    r = CliRunner().invoke(main, ["export", mm, "-m", "refmodel-polytopic", "--json"])
    assert r.exit_code == 3 and "multimodel uncertainty" in r.output
    bad = multimodel_spec(55, **SMALL)
    bad["uncertainty"]["multimodel"]["weights"] = [1.0, 2.0]
    r = CliRunner().invoke(main, ["validate", write("bad", bad)])
    assert r.exit_code == 2 and "uncertainty.multimodel.weights" in r.output
    bad = multimodel_spec(55, **SMALL)
    bad["uncertainty"]["multimodel"]["models"][2]["C"] = [[1.0, 0.0]]
    r = CliRunner().invoke(main, ["validate", write("bad2", bad)])
    assert r.exit_code == 2 and "models[2].C" in r.output
    st = stochastic_spec(23, controller=False, **SMALL)
    st["design"] = {"method": "stochastic-refmodel-alt"}
    r = CliRunner().invoke(main, ["design", write("st", st), "--runs", "20", "--out", str(tmp_path / "st")])
    assert r.exit_code == 2 and "evaluation.threshold.options.plants" in r.output  # before: exit 3, no path
    mm = multimodel_spec(55, controller=False, **SMALL)
    mm["design"] = {"method": "unified"}
    r = CliRunner().invoke(main, ["design", write("mm_open", mm), "--runs", "20", "--json"])
    assert r.exit_code == 0, r.output
    un = json.loads(r.output)["assessment"]["uncertainty"]
    assert un["plants"] == 5 and un["nominal_model"] == 0 and set(un["fdr_min"]) == {"s_big", "a_big", "s_tiny"}
    nb, _, o, _ = designed("norm-bounded, closed loop, discrete")
    r = CliRunner().invoke(main, ["export", write("nb", nb), "-m", "uncertainty-as-disturbance", "--json"])
    assert r.exit_code == 0, r.output
    cert = json.loads(r.output)["certificate"]
    assert cert["gamma_dr"] == pytest.approx(o.result.checks["certified_gamma_dr"], rel=1e-12)
    assert cert["loop"].startswith("closed") and cert["uncertainty"] == "norm_bounded"


@pytest.mark.slow
def test_fdr_requirement_met_on_the_nominal_plant_only_is_qualified():
    """A model set on which the actuator acts with 5 % of its nominal effect in models 2 and 3: the FDR requirement
    on the actuator fault is met on the nominal plant, the own Monte Carlo shows models 2 and 3 missing the fault
    (FDR ≤ FAR + binomial noise) and the pipeline's per-model FDR agrees; the requirements are then not reported
    as plainly met: by default (fdr_on: both) the requirement fails on the worst sampled model, and with fdr_on:
    nominal the status names the worst model's FDR. Before: "met" with no qualification."""
    from fdi_cli.pipeline import run_design
    from fdi_cli.report.status import requirement_status

    d = multimodel_spec(31, amplitude=1.0, **SMALL)
    for mo in d["uncertainty"]["multimodel"]["models"][2:4]:
        Ef = np.array(mo["Ef"])
        Ef[:, 1] *= 0.05
        mo["Ef"] = Ef.tolist()
    d["simulation"]["scenarios"] = d["simulation"]["scenarios"][1:2]
    d["simulation"]["scenarios"][0]["magnitude"] = 1.0
    d["design"] = {"method": "unified"}
    d["requirements"] = {"far": 0.1, "fdr": {"a_big": 0.95}}
    out = run_design(load_spec(d))
    req = out.requirements
    assert [i["met"] for i in req["items"] if i["what"].startswith("fdr[a_big]")] == [True, False], req["items"]
    d["requirements"]["fdr_on"] = "nominal"
    out = run_design(load_spec(d))
    req, a = out.requirements, out.assessment
    assert [i["met"] for i in req["items"] if i["what"].startswith("fdr[a_big]")] == [True]
    mine = own_monte_carlo(d, exported(out.spec, out.primary), out.threshold["value"], scaled(200, 60), seed=3)
    per = np.array(mine["fdr"]["a_big"])
    assert per[2] <= 0.2 and per[3] <= 0.2 and per[0] >= 0.95, per
    pipe = a["uncertainty"]["scenarios"]["a_big"]["fdr_per_plant"]
    assert pipe[2] <= 0.2 and pipe[3] <= 0.2, pipe
    assert any(q.startswith("fdr[a_big]") for q in req["qualified"]), req
    status = requirement_status({"requirements": req["items"], "requirements_declared": True, "threshold": None,
                                 "requirements_qualified": req["qualified"]})
    assert status.startswith("met, but") and "sampled from the declared uncertainty the worst plant's FDR" in status


def _threshold_holds_its_far(mine, runs, th, a):
    """The own Monte Carlo's FAR (``mine``, ``runs`` per plant) is within the threshold's 99 % interval plus 4
    binomial σ, and agrees with the pipeline's FAR over its sampled plants and its per-fault FDR (``a``)."""
    far = np.array(mine["far"])
    n = far.size * runs
    mean = float(far.mean())
    assert mean <= th["far_interval_99"][1] + 4 * np.sqrt(mean * (1 - mean) / n) + 1 / n, (mean, th["far_interval_99"])
    assert _agree(mean, n, a["far_uncertain"]["far"], a["far_uncertain"]["runs"]), (mean, a["far_uncertain"])
    _fdr_agrees(mine, a["uncertainty"], n)


@pytest.mark.slow
def test_threshold_over_a_polytope_covers_its_far_on_sampled_plants():
    """A closed-loop polytope with a known input (so that R_u ≠ 0 off the nominal plant): the ``plants: sampled``
    simulation threshold (Sec. 11.3: the FAR over the uncertainty as a probability, the plants being the vertices and
    Dirichlet(1) points, as the threshold samples them) holds its FAR on an own Monte Carlo over the vertices and
    fresh Dirichlet(1) plants: the FAR measured here is ≤ the upper end of the threshold's 99 % interval + 4 σ, and
    agrees with the pipeline's over its sampled plants. (The uncertainty matters here: the nominal-plant threshold,
    1.81 against 2.72, gave a FAR of 0.52 on the sampled plants.)"""
    from fdi_cli.assessment import assess

    d = polytopic_spec(61, size=0.9, amplitude=5.0, **SMALL)
    s, o, e = design_and_export(d, "unified")
    th, a, _ = assess(s, o)
    runs = scaled(40, 20)  # on 50 plants, the vertices among them, as the assessment samples them
    plants = plants_of(d, np.random.default_rng(4), 50 - 3, alpha=1.0)
    mine = own_monte_carlo(d, e, th["value"], runs, seed=8, plants=plants)
    _threshold_holds_its_far(mine, runs, th, a)


@pytest.mark.slow
def test_threshold_over_a_norm_bounded_delta_in_every_matrix_covers_its_far():
    """Δ in A, C, E_d, F_d (E, F, G, J) of a closed loop with a known input: the ``plants: sampled`` threshold holds
    its FAR on an own Monte Carlo over plants perturbed here, [A E_d; C F_d] + [E; F] Δ [G J], with Δ distributed as
    the threshold samples it (scalar Δ: ±bound on a quarter of the plants, uniform in [−bound, bound] on the
    others); and the pipeline's FAR over its sampled plants agrees with the own one within binomial noise. (The
    uncertainty matters here: the nominal-plant threshold, 0.904 against 1.030, gave a FAR of 0.38 on the sampled
    plants.)"""
    from fdi_cli.assessment import assess

    d = norm_bounded_spec(62, size=0.9, full=True, amplitude=5.0, **SMALL)
    s, o, e = design_and_export(d, "unified")
    th, a, _ = assess(s, o)
    runs = scaled(40, 20)  # on 50 plants, 12 of them on the boundary, as the assessment samples them
    rng = np.random.default_rng(6)
    b = d["uncertainty"]["norm_bounded"]["bound"]
    deltas = [b * rng.choice([-1.0, 1.0]) if i < 12 else rng.uniform(-b, b) for i in range(50)]
    base = plants_of(d, rng, 1)[0]  # one sampled plant: recover the nominal one and the Δ channel from the spec
    nb = d["uncertainty"]["norm_bounded"]
    E, F, G, J = (np.array(nb[k], float).reshape(shape) for k, shape in
                  (("E", (3, 1)), ("F", (2, 1)), ("G", (1, 3)), ("J", (1, 2))))
    A, B, C, D = (np.array(d["plant"][k]) for k in "ABCD")
    Ed, Fd = np.array(d["disturbances"][0]["B"]), np.array(d["disturbances"][0]["D"])
    plants = [(A + E * x @ G, B, C + F * x @ G, D, Ed + E * x @ J, Fd + F * x @ J) + base[6:] for x in deltas]
    mine = own_monte_carlo(d, e, th["value"], runs, seed=9, plants=plants)
    _threshold_holds_its_far(mine, runs, th, a)


@pytest.mark.slow
def test_console_and_report_show_the_verdict_over_the_sampled_plants(tmp_path):
    """The actuator acts with 5 % of its nominal effect in every model: the fault is detected on the nominal plant,
    and the own Monte Carlo over the models shows it at the false-alarm level; the console line of the scenario and
    the report's summary box say so (before: only the nominal verdict, "detected FDR 1", was printed)."""
    import yaml
    from click.testing import CliRunner

    from fdi_cli.cli import main

    d = multimodel_spec(31, amplitude=1.0, **SMALL)
    for mo in d["uncertainty"]["multimodel"]["models"]:
        Ef = np.array(mo["Ef"])
        Ef[:, 1] *= 0.05
        mo["Ef"] = Ef.tolist()
    d["simulation"]["scenarios"] = d["simulation"]["scenarios"][:2]
    d["simulation"]["scenarios"][1]["magnitude"] = 1.0
    d["design"] = {"method": "unified"}
    d["report"] = {"formats": ["md"]}
    p = tmp_path / "weak.yaml"
    p.write_text(yaml.safe_dump(d))
    r = CliRunner().invoke(main, ["design", str(p), "--out", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    line = next(x for x in r.output.splitlines() if x.strip().startswith("a_big"))
    assert line.split()[1] == "detected" and "not detected on any of the 5 sampled plants" in line, line
    box = (tmp_path / "out" / "report.md").read_text()
    assert "1 on every sampled plant (s_big)" in box
    s, o, e = design_and_export(d, "unified")
    from fdi_cli.assessment import assess

    th, _, _ = assess(s, o)
    runs = scaled(200, 60)
    mine = own_monte_carlo(d, e, th["value"], runs, seed=2)
    far, fdr = float(np.mean(mine["far"])), float(np.mean(mine["fdr"]["a_big"]))
    assert fdr <= far + 4 * np.sqrt(far * (1 - far) / (5 * runs)) + 2 / (5 * runs), (fdr, far)
