"""Optimal / weighted fault identification and fault-size estimation (Ding 2008, Secs. 14.3–14.5,
(14.19)–(14.50), Lemma 7.7, Algorithms 14.4–14.7, Example 14.2).

Design form (14.3)–(14.4): r = y − ŷ is the residual of an FDF (gain L: L = 0 when A is stable, so that
Ḡ_f = G_yf as in Example 14.2; otherwise the ``fdf`` Riccati gain), Ḡ_f = N̂_f, Ḡ_d = N̂_d, and f̂ = R r.

Methods
-------
* ``fid-optimal`` — the general (G)OFIP (14.19)/(14.26) with the disturbance included, in the
  reference-model form [not the book's wording; the book leaves the constrained problems (14.40)–(14.47)
  to "known H∞ techniques"]::

      min_{R ∈ RH∞}  ‖[ W(s) − R Ḡ_f ,  ρ R Ḡ_d ]‖∞,        W(s) = w(s) I_kf  (default w = 1)

  solved *exactly over full-order filters* as an H∞ filter LMI (bounded-real lemma, Lemma 7.8, with the
  Lyapunov matrix P = [[Y, Q], [Q, Q]]) on the plant augmented by the states of W, via
  :mod:`fdi_cli.numerics.lmi` (Clarabel, re-verified). ρ (option ``rho``) weighs the disturbance/noise.
  Norm: H∞ (induced L2). Reported: the LMI optimum γ* and the index of the exported generator.
  Thm 14.5 warning: with w = 1 and Ḡ_f non-minimum phase (incl. zeros at ∞) the optimum is ≥ 1 (R = 0
  is optimal without disturbance), so a frequency weighting is needed. In that case γ* = |w| is taken in
  closed form (:func:`constant_weight_optimum`) instead of minimising γ onto the boundary of the LMI's strict
  feasible set, and the LMI is retried in balanced, time-scaled coordinates when it fails in the plant's
  (:mod:`fdi_cli.design.identification.filter_lmi`).
* ``fid-weighted`` — GOFIP per channel (14.27)–(14.29) with a user weighting w̄(s) (Alg. 14.6 with the
  unconstrained step 3 solved by Alg. 14.4, Francis's Nehari procedure; the value is cross-checked with
  Lemma 7.7 (14.30)): g_i = g_o ḡ_i g_jω, min_q̄ ‖w̄ − q̄ ḡ_i‖∞ = λ, q_i = q̄ g_o⁻¹, so
  f̂_i = q_i g_i f_i ≈ w̄ g_jω f_i with an all-pass error of magnitude λ (‖w̄ g_jω − q_i g_i‖∞ = λ‖g_jω‖∞).
* ``fid-size`` — Alg. 14.5 / 14.7 (w_i = g̃_i = ḡ_i g_jω, q̄ = 1, q_i = g_o⁻¹): f̂_i = g̃_i f_i exactly;
  ‖f̂_i‖₂ ≈ ‖f_i‖₂ (14.49)–(14.50) where |g_jω(jω)| ≈ 1 (band reported).

The per-channel methods need fault channels that are already isolated (Ḡ_f a permuted diagonal, e.g. the
residuals of Example 13.4, or a plant whose faults act on separate outputs); otherwise use fid-optimal or
isolate first (Ch. 13). No disturbance constraint in the per-channel methods (the disturbance is assumed
weak, as in Example 14.2) unless option ``gamma`` is given: then the constrained problems (14.43) (fid-size,
which is also the convex restriction of (14.46)–(14.47)) and (14.45) (fid-weighted) are solved by
:mod:`fdi_cli.design.identification.constrained`; the disturbance gain ‖q_i g_d,i‖∞ recomputed from the
exported filter is reported (and checked < γ).

Discrete time (not in the book: Secs. 14.3–14.5 are stated in s): every construction is carried out on the
bilinear image z = (1 + s)/(1 − s), which preserves RH∞ and every H∞ norm — the factorisation g = g_o ḡ g_jω
(zeros outside the unit disc → ḡ; a delay z⁻¹ is inner), Alg. 14.4, Lemma 7.7 (|w̄(z_0)|), the constrained
LMIs and the filter LMI of fid-optimal (there equivalent to the discrete BRL) — and the filter is mapped back.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.identification.dc_zero import dc_zero_warnings
from fdi_cli.design.identification.perfect import _faults
from fdi_cli.design.identification.scalar_tf import (
    cancel_tf,
    freq_grid,
    from_design_domain,
    poly_mul,
    ss_difference,
    ss_from_design_domain,
    ss_stack,
    ss_to_design_domain,
    ss_to_tf,
    tf_to_ss,
    tf_value,
    to_design_domain,
)
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import is_stable, unstable_mask
from fdi_cli.numerics.statespace import SS, series
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, List, Map, Matrix, Num, Str, Vector

OPT, WTD, SIZE = "fid-optimal", "fid-weighted", "fid-size"


def weighting_tf(opt, method, discrete: bool = False):
    """w(s) (w(z) for discrete plants) from option {num, den} or {A, B, C, D} (SISO)."""
    if opt is None:
        return None
    if opt.get("num") is not None:
        num, den = opt["num"], opt.get("den") if opt.get("den") is not None else np.array([1.0])
        tf = cancel_tf(num, den)
    elif opt.get("A") is not None:
        D = opt.get("D") if opt.get("D") is not None else np.zeros((1, 1))
        sys = SS(opt["A"], opt["B"], opt["C"], D)
        if sys.n_inputs != 1 or sys.n_outputs != 1:
            raise MethodNotApplicable(method, "the weighting must be SISO (it is applied to every fault channel)")
        tf = ss_to_tf(sys)
    else:
        raise MethodNotApplicable(method, "weighting: give num/den or A, B, C, D")
    if len(tf[0]) > len(tf[1]):
        raise MethodNotApplicable(method, "the weighting w(s) must be proper")
    poles = np.roots(tf[1]) if len(tf[1]) > 1 else np.zeros(0)
    if not is_stable(poles, discrete, zeros=True):  # polynomial roots
        raise MethodNotApplicable(method, "the weighting w must be stable (w ∈ RH∞: poles "
                                  + ("inside the unit disc)" if discrete else "in the open left half plane)"))
    return tf


def channel_factors(g, tau=0.1):
    """g = g_o ḡ g_jω (Ding 2008, Alg. 14.6 step 1 / Alg. 14.5 step 1, SISO): ḡ inner with the open-RHP
    zeros, g_jω the jω zeros (poles taken from g's real poles, slowest first — Example 14.2 — else −1/τ)
    and the zeros at ∞ (1/(τs+1)^r), g_o biproper and invertible in RH∞."""
    num, den = g
    z = np.roots(num) if len(num) > 1 else np.zeros(0)
    allr = np.concatenate([z, np.roots(den) if len(den) > 1 else np.zeros(0)])
    sc = max(1.0, float(np.max(np.abs(allr)))) if allr.size else 1.0
    tol = defaults["boundary_rtol"] * sc
    rhp = [x for x in z if x.real > tol]
    jw = [x for x in z if abs(x.real) <= tol]
    r = len(den) - len(num)
    gi = (np.real(np.poly(rhp)) if rhp else np.array([1.0]), np.real(np.poly([-np.conj(x) for x in rhp])) if rhp else np.array([1.0]))
    real_poles = sorted([p.real for p in (np.roots(den) if len(den) > 1 else []) if abs(p.imag) <= tol and not unstable_mask(p, False, zeros=True)],
                        key=abs)
    apoles = [real_poles[k] if k < len(real_poles) else -1.0 / tau for k in range(len(jw))]
    gjw_num = np.real(np.poly(jw)) if jw else np.array([1.0])
    gjw_den = poly_mul(np.real(np.poly(apoles)) if apoles else np.array([1.0]), *([np.array([tau, 1.0])] * r))
    go = cancel_tf(poly_mul(num, gi[1], gjw_den), poly_mul(den, gi[0], gjw_num))
    return {"g_o": go, "g_inner": gi, "g_jw": (gjw_num, gjw_den), "rhp_zeros": rhp, "jw_zeros": jw,
            "relative_degree": r}


def _split_antistable(tf):
    """(A_i, b_i, c_i) of the strictly proper anti-stable part of tf (ordered Schur + Sylvester)."""
    from scipy.linalg import schur, solve_sylvester

    sys = tf_to_ss(tf)
    T, Z, k = schur(sys.A, output="real", sort="rhp")
    if k == 0:
        return None
    B, C = Z.T @ sys.B, sys.C @ Z
    A11, A12, A22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X = solve_sylvester(A11, -A22, -A12) if A22.size else np.zeros((k, 0))
    return A11, B[:k] - X @ B[k:], C[:, :k]


def nehari_scalar(w, gi):
    """Ding 2008, Alg. 14.4 (Francis): min_q ‖w − q ḡ‖∞ over q ∈ RH∞ for inner ḡ. Returns (λ, q, info)."""
    p = cancel_tf(np.polymul(w[0], gi[1]), np.polymul(w[1], gi[0]))  # p = ḡ⁻¹ w
    part = _split_antistable(p)
    if part is None:
        return 0.0, p, {}
    Ai, b, c = part
    ct = TimeDomain()  # Alg. 14.4 is stated in continuous time (discrete plants are mapped to it)
    Lc = ct.lyapunov(Ai, -b @ b.T)[0]  # Ai Lc + Lc Aiᵀ = b bᵀ (Ai antistable)
    Lo = ct.lyapunov(Ai.T, -c.T @ c)[0]
    ev, V = np.linalg.eig(Lc @ Lo)
    j = int(np.argmax(ev.real))
    lam = float(np.sqrt(max(ev[j].real, 0.0)))
    info = {"L_c": Lc, "L_o": Lo, "lambda_sq": lam ** 2}
    if lam <= 1e-14:
        return 0.0, p, info
    th = np.real(V[:, j]).reshape(-1, 1)
    th = th / np.linalg.norm(th)
    nth, dth = ss_to_tf(SS(Ai, th, c, np.zeros((1, 1))))
    nph, dph = ss_to_tf(SS(-Ai.T, Lo @ th / lam, b.T, np.zeros((1, 1))))
    # χ = p − λ θ/φ = p − λ nθ dφ / (dθ nφ)
    num = np.polysub(poly_mul(p[0], dth, nph), lam * poly_mul(nth, dph, p[1]))
    q = cancel_tf(num, poly_mul(p[1], dth, nph))
    return lam, q, info


def lemma_7_7_value(w, zeros):
    """Ding 2008, Lemma 7.7 / (14.30): min_q ‖w − q ḡ‖∞ from the Pick matrices (distinct RHP zeros)."""
    if not zeros:
        return 0.0
    s = np.asarray(zeros, complex)
    P1 = 1.0 / (s[:, None] + np.conj(s)[None, :])
    ws = tf_value(w, s)
    P2 = (ws[:, None] * np.conj(ws)[None, :]) * P1
    e, U = np.linalg.eigh((P1 + P1.conj().T) / 2)
    Ph = U @ np.diag(e ** -0.5) @ U.conj().T
    return float(np.sqrt(max(np.linalg.eigvalsh(Ph @ P2 @ Ph).max(), 0.0)))


# ---- plant → isolated channels ---------------------------------------------------------------------

def _ts(plant):
    return TimeDomain.of(plant.discrete, plant.ts).ts


def _fdf_gain(plant, opts, method):
    from fdi_cli.design.observer_parity.fdf import observer_gain

    if opts.get("L") is not None:
        return observer_gain(plant, {"L": opts["L"]})[0], "given"
    if SS(plant.A, np.zeros((plant.n, 0)), np.zeros((0, plant.n)), np.zeros((0, 0)), _ts(plant)).is_stable():
        return np.zeros((plant.n, plant.m)), "L = 0 (A stable: Ḡ_f = G_yf)"
    return observer_gain(plant, {})[0], "riccati"


def _channels(plant, faults, L, method):
    """Ḡ_f = N̂_f must be a permuted diagonal: fault j → output row[j]."""
    A0 = plant.A - L @ plant.C
    cols = [f.column for f in faults]
    Nf = SS(A0, plant.Ef[:, cols] - L @ plant.Ff[:, cols], plant.C, plant.Ff[:, cols], _ts(plant))
    pts = np.array([0.3 + 0.7j, 1.1 + 2.3j, 0.05 + 5j, 4 + 0.5j]) * max(1.0, float(np.median(np.abs(np.linalg.eigvals(A0)))) if plant.n else 1.0)
    G = np.abs(Nf.freqresp(pts))  # (npts, m, kf)
    Gm = G.max(axis=0)
    rows = [int(np.argmax(Gm[:, j])) for j in range(len(faults))]
    ok = len(set(rows)) == len(rows)
    for j, i in enumerate(rows):
        off = np.delete(Gm[:, j], i)
        if Gm[i, j] <= 1e-12 or (off.size and off.max() > 1e-8 * Gm[i, j]):
            ok = False
        other = np.delete(Gm[i, :], j)
        if other.size and other.max() > 1e-8 * Gm[i, j]:
            ok = False
    if not ok:
        raise MethodNotApplicable(method, "the fault channels are not isolated (Ḡ_f is not a permuted diagonal): "
                                  "isolate first (Ch. 13, e.g. the isolation filter or fid-two-step) or use "
                                  "fid-optimal (Ding 2008, (14.27)–(14.29))")
    Nd = SS(A0, plant.Ed - L @ plant.Fd, plant.C, plant.Fd, _ts(plant))
    return rows, Nf, Nd


def _band(omega, mag, level):
    ok = mag >= level
    if not np.any(ok):
        return None
    return [float(omega[ok].min()), float(omega[ok].max())]


def _match_channel(g, nd_row, wbar, opts, method, name, tau, dt):
    """Alg. 14.5–14.7 on one isolated channel g (design domain): the factorisation g = g_o ḡ g_jω, the
    matching problem min ‖W − q̄ Ḡ‖∞ in q̄ (Alg. 14.5/14.7: W = Ḡ = 1; Alg. 14.6: W = w̄, Ḡ = ḡ, by Nehari,
    Alg. 14.4; with option ``gamma`` the constrained problem with the disturbance row ``nd_row``) and
    q = q̄ g_o⁻¹. Returns a dict of the factors, q̄, q, the target (W X) and the claimed index."""
    from fdi_cli.numerics.norms import hinf_norm

    one = (np.array([1.0]), np.array([1.0]))
    fac = channel_factors(g, tau)
    go, gi, gjw = fac["g_o"], fac["g_inner"], fac["g_jw"]
    if dt and np.real(tf_value(gi, 0.0)) < 0:  # DT: ḡ(z = 1) = +1 (a delay becomes z⁻¹, not −z⁻¹)
        gi, go = (-gi[0], gi[1]), (-go[0], go[1])
    if len(go[0]) != len(go[1]) or (len(go[0]) > 1 and not is_stable(np.roots(go[0]), False, zeros=True)):
        raise NumericsError(f"{method}: g_o of {name} is not invertible in RH∞ (factorisation failed)")
    # the matching problem min ‖W − q̄ Ḡ‖∞ in q̄ (Alg. 14.5/14.7: W = Ḡ = 1; Alg. 14.6: W = w̄, Ḡ = ḡ)
    # and target − q g = (W − q̄ Ḡ) X with X = ḡ g_jω (Alg. 14.5/14.7) or g_jω (Alg. 14.6)
    W, Gb = (one, one) if method == SIZE else (wbar, gi)
    X = cancel_tf(poly_mul(gi[0], gjw[0]), poly_mul(gi[1], gjw[1])) if method == SIZE else gjw
    target = cancel_tf(poly_mul(W[0], X[0]), poly_mul(W[1], X[1]))  # g̃ = ḡ g_jω or w̄ g_jω
    lam, qbar, info = nehari_scalar(W, Gb) if method == WTD else (0.0, one, {})
    lem = (lemma_7_7_value(W, fac["rhp_zeros"]) if method == WTD and len(set(np.round(fac["rhp_zeros"], 8)))
           == len(fac["rhp_zeros"]) else (0.0 if method == SIZE else None))
    gjw_inf = hinf_norm(tf_to_ss(gjw))
    claim = lam * gjw_inf
    cons = None
    gamma = opts.get("gamma")
    if gamma is not None:
        from fdi_cli.design.identification.constrained import constrained_matching

        h = series(ss_to_design_domain(nd_row), tf_to_ss(cancel_tf(go[1], go[0])))  # g_o⁻¹ g_d,i
        qbar, cons = constrained_matching(W, Gb, h, float(gamma), opts, method, name, lower=lam)
        err_tf = cancel_tf(np.polysub(poly_mul(W[0], qbar[1], Gb[1]), poly_mul(qbar[0], Gb[0], W[1])),
                           poly_mul(W[1], qbar[1], Gb[1]))
        claim = hinf_norm(tf_to_ss(cancel_tf(poly_mul(err_tf[0], X[0]), poly_mul(err_tf[1], X[1]))))
    q = cancel_tf(np.polymul(qbar[0], go[1]), np.polymul(qbar[1], go[0]))
    if len(q[1]) > 1 and not is_stable(np.roots(q[1]), False, zeros=True):
        raise NumericsError(f"{method}: q_{name} is unstable (pole–zero cancellation of the Nehari step failed)")
    if len(q[0]) > len(q[1]):
        raise NumericsError(f"{method}: q_{name} is improper")
    return {"fac": fac, "go": go, "gi": gi, "gjw": gjw, "W": W, "Gb": Gb, "target": target, "lam": lam,
            "qbar": qbar, "info": info, "lem": lem, "claim": claim, "cons": cons, "q": q}


def _channel_report(mt, name, g_p, q_p, target_p, row, om, pts, method, dt, gamma):
    """The checks entry, the weighting-plot data and the note of one channel (``mt`` from :func:`_match_channel`)."""
    fac, go, gi, gjw, qbar, lam, cons = mt["fac"], mt["go"], mt["gi"], mt["gjw"], mt["qbar"], mt["lam"], mt["cons"]
    sd = 1j * np.logspace(-3, 3, 300)  # design-domain grid (the all-pass check)
    wv, qg, gj = tf_value(target_p, pts), tf_value(q_p, pts) * tf_value(g_p, pts), tf_value(from_design_domain(gjw, dt), pts)
    err_allpass = (float(np.max(np.abs(np.abs(tf_value(mt["W"], sd) - tf_value(qbar, sd) * tf_value(mt["Gb"], sd))
                                       - lam)))
                   if method == WTD and cons is None else 0.0)
    chk = {"output_row": row, "g": [g_p[0].tolist(), g_p[1].tolist()],
           "g_o": [go[0].tolist(), go[1].tolist()],
           "g_inner": [gi[0].tolist(), gi[1].tolist()], "g_jw": [gjw[0].tolist(), gjw[1].tolist()],
           "q": [q_p[0].tolist(), q_p[1].tolist()], "qbar": [qbar[0].tolist(), qbar[1].tolist()],
           "rhp_zeros": [[float(x.real), float(x.imag)] for x in fac["rhp_zeros"]],
           "jw_zeros": [[float(x.real), float(x.imag)] for x in fac["jw_zeros"]],
           "zeros_at_infinity": fac["relative_degree"], "nehari_lambda": lam, "lemma_7_7": mt["lem"],
           "claimed_index": mt["claim"], "allpass_deviation": err_allpass,
           "target": [target_p[0].tolist(), target_p[1].tolist()],
           "weighting_plot": {"omega": om.tolist(), "abs_w": np.abs(wv).tolist(),
                              "abs_qg": np.abs(qg).tolist(), "abs_error": np.abs(wv - qg).tolist()}}
    if cons is not None:
        chk["constrained"] = cons
    chk.update({k: v for k, v in mt["info"].items() if k == "lambda_sq"})
    data = np.vstack([om, wv.real, wv.imag, qg.real, qg.imag])
    mag = np.abs(wv)
    band = _band(om, mag, np.max(mag) / np.sqrt(2))
    what = "g̃ f = ḡ g_jω f" if method == SIZE else "w̄ g_jω f"
    note = (f"f̂_{name} estimates {what} (transfer {np.round(target_p[0], 4).tolist()}/"
            f"{np.round(target_p[1], 4).tolist()} in {'z' if dt else 's'}), pass band ≈ {band} rad/s within "
            f"the grid [{om[0]:g}, {om[-1]:g}]")
    if cons is not None:
        note += (f"; disturbance-constrained ({cons['problem']}): ‖q̄ g_o⁻¹ g_d‖∞ = {cons['disturbance_gain']:.6g}"
                 f" < γ = {float(gamma):g}, ‖target − q g‖∞ = {mt['claim']:.6g}")
    elif method == WTD:
        note += f"; error w̄ − q̄ḡ all-pass with |·| = λ = {lam:.6g} (Alg. 14.4), ‖w̄g_jω − q g‖∞ = {mt['claim']:.6g}"
    else:
        bj = _band(om, np.abs(gj), 0.9)
        note += (f"; exact (error 0, Alg. 14.5); ‖f̂‖₂ ≈ ‖f‖₂ and RMS ratio ≈ 1 (14.49)–(14.50) only for faults "
                 f"with spectrum where |g_jω| ≥ 0.9, i.e. ω ∈ {bj} rad/s (|ḡ| = 1)")
    if not fac["rhp_zeros"] and not fac["jw_zeros"] and fac["relative_degree"] == 0:
        note += "; g has no closed-RHP zeros: perfect identification possible (Thm 14.1)"
    return chk, data, note


def _channel_bank(plant, L, qs, rows, faults, chk, gamma, method, ts):
    """The generator f̂_j = q_j r_{row j} on the FDF residual, checked independently through the plant:
    ‖target − R_f,jj‖∞ against the claimed index per channel, and the disturbance gain (< γ if given)."""
    from fdi_cli.design.optimal.unified import fdf_generator
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import hinf_norm

    fdf = fdf_generator(plant, L, np.eye(plant.m))
    gen = None
    for q, i in zip(qs, rows):
        qj = series(fdf.rows([i]), tf_to_ss(q, ts))
        gen = qj if gen is None else ss_stack(gen, qj)
    form = internal_form(plant, gen)
    fs = form.slices["f"].start
    for j, f in enumerate(faults):
        Rf = form.system.rows([j]).columns([fs + f.column])
        err = hinf_norm(ss_difference(tf_to_ss(cancel_tf(*[np.array(x) for x in chk[f.name]["target"]]), ts), Rf))
        chk[f.name]["achieved_index"] = err
        if abs(err - chk[f.name]["claimed_index"]) > 1e-6 * max(1.0, err):
            raise NumericsError(f"{method}: achieved ‖target − q g‖∞ = {err:.6g} ≠ claimed {chk[f.name]['claimed_index']:.6g}")
        dg = hinf_norm(form.block("d").rows([j])) if plant.kd else 0.0
        chk[f.name]["disturbance_gain"] = dg
        if gamma is not None and dg >= float(gamma):
            raise NumericsError(f"{method}: the exported filter violates ‖q g_d,{f.name}‖∞ < γ: {dg:.6g} ≥ {float(gamma):g}")
    return gen


def _design_channels(plant, opts, method):
    """Alg. 14.5–14.7 per isolated channel; discrete plants on the bilinear image (see ``to_design_domain``);
    with option ``gamma`` the constrained problems (14.43)/(14.45)/(14.46)–(14.47) (module
    :mod:`fdi_cli.design.identification.constrained`)."""
    faults = _faults(plant, opts.get("faults"), method)
    tau = float(opts.get("tau", 0.1))
    dt, ts = plant.discrete, _ts(plant)
    L, how = _fdf_gain(plant, opts, method)
    rows, Nf, Nd = _channels(plant, faults, L, method)
    wbar_p = weighting_tf(opts.get("weighting"), method, dt) if method == WTD else None
    if method == WTD and wbar_p is None:
        raise MethodNotApplicable(method, "option weighting (w̄ as num/den or A, B, C, D) is required "
                                  "(Ding 2008, Alg. 14.6 step 2); use fid-size for w = g̃")
    wbar = to_design_domain(wbar_p, dt) if wbar_p is not None else None
    gamma = opts.get("gamma")
    qs, chk, notes, mats = [], {}, [], {}
    om = freq_grid(ts, 300)
    pts = TimeDomain(ts).boundary_points(om)
    for j, (f, i) in enumerate(zip(faults, rows)):
        g_p = ss_to_tf(Nf.rows([i]).columns([j]))
        mt = _match_channel(to_design_domain(g_p, dt), Nd.rows([i]), wbar, opts, method, f.name, tau, dt)
        q_p, target_p = from_design_domain(mt["q"], dt), from_design_domain(mt["target"], dt)
        qs.append(q_p)
        chk[f.name], mats[f"weighting_data_{f.name}"], note = _channel_report(mt, f.name, g_p, q_p, target_p, i,
                                                                               om, pts, method, dt, gamma)
        notes.append(note)
    gen = _channel_bank(plant, L, qs, rows, faults, chk, gamma, method, ts)
    chk["fdf_gain"] = how
    chk["estimated"] = {f.name: chk[f.name]["target"] for f in faults}
    if dt:  # reports which quantities are in s and which in z (the bilinear design domain of discrete plants)
        chk["design_domain"] = ("bilinear image s = (z − 1)/(z + 1): g_o, g_inner, g_jw, qbar, rhp_zeros are in s; "
                                "g, q, target in z")
    names = tuple(f"fhat_{f.name}" for f in faults)
    rg = ResidualGenerator(gen, method, opts, names, {"L": L, **mats}, estimates={f.name: k for k, f in enumerate(faults)})
    tail = (f"the disturbance is constrained: ‖q_i g_d,i‖∞ < γ = {float(gamma):g} (Ding 2008, (14.40)/(14.45)/(14.47))"
            if gamma is not None else "the disturbance is not constrained (assumed weak, Example 14.2); see "
            "checks.<fault>.disturbance_gain or give option gamma")
    return DesignResult(rg, checks=chk, notes=notes + [tail])


def design_weighted(plant, opts):
    """Ding 2008, Alg. 14.6 with step 3 by Alg. 14.4 (Nehari), value checked by Lemma 7.7 (14.30)."""
    res = _design_channels(plant, opts, WTD)
    res.warnings += dc_zero_warnings(plant, _faults(plant, opts.get("faults"), WTD), WTD,
                                     weighting_tf(opts.get("weighting"), WTD, plant.discrete))
    return res


def design_size(plant, opts):
    """Ding 2008, Alg. 14.5 / 14.7: q_i = g_o⁻¹, f̂_i = ḡ_i g_jω f_i, ‖f̂_i‖₂ ≈ ‖f_i‖₂ (14.49)."""
    res = _design_channels(plant, opts, SIZE)
    res.warnings += dc_zero_warnings(plant, _faults(plant, opts.get("faults"), SIZE), SIZE)
    return res


# ---- fid-optimal: H∞ filter LMI with a dynamic weighting ---------------------------------------------

def optimal_setup(plant, opts, method):
    """The common data of the optimal FIF problems: faults, FDF gain L0, ρ, w and the generalised plant
    [z; y] = [[ρ·0, W], [ρḠ_d, Ḡ_f]] [d; f] of the error z − f̂ = [W − RḠ_f, ρRḠ_d] [f; d] (ordering d, f):
    x_a = [x_FDF; x_W], (A_a, B_a, C_y, D_y, C_z, D_z) in the plant's time domain."""
    from scipy.linalg import block_diag

    faults = _faults(plant, opts.get("faults"), method)
    L0, how = _fdf_gain(plant, opts, method)
    rho = float(opts.get("rho", 1.0) if opts.get("rho") is not None else 1.0)
    cols = [f.column for f in faults]
    n, m, kd, kf = plant.n, plant.m, plant.kd, len(cols)
    w = weighting_tf(opts.get("weighting"), method, plant.discrete) or (np.array([1.0]), np.array([1.0]))
    ws = tf_to_ss(w)
    nw = ws.n
    Aw = block_diag(*([ws.A] * kf)) if nw else np.zeros((0, 0))
    Bw_ = block_diag(*([ws.B] * kf)) if nw else np.zeros((0, kf))
    Cw = block_diag(*([ws.C] * kf)) if nw else np.zeros((kf, 0))
    Dw = float(ws.D[0, 0]) * np.eye(kf)
    Bd, Dd = rho * (plant.Ed - L0 @ plant.Fd), rho * plant.Fd
    Bf, Df = plant.Ef[:, cols] - L0 @ plant.Ff[:, cols], plant.Ff[:, cols]
    aug = {"A": block_diag(plant.A - L0 @ plant.C, Aw),
           "B": np.vstack([np.hstack([Bd, Bf]), np.hstack([np.zeros((kf * nw, kd)), Bw_])]),
           "Cy": np.hstack([plant.C, np.zeros((m, kf * nw))]), "Dy": np.hstack([Dd, Df]),
           "Cz": np.hstack([np.zeros((kf, n)), Cw]), "Dz": np.hstack([np.zeros((kf, kd)), Dw])}
    return faults, L0, how, rho, w, nw, aug


def fault_zeros(plant, faults):
    """The invariant zeros of Ḡ_f = (A, E_f, C, F_f) on the selected faults, those in the closed unstable region
    (closed RHP, or on/outside the unit circle) and whether there are zeros at ∞ (rank F_f < k_f).

    Parameters
    ----------
    plant : Plant
    faults : list
        The identified additive faults.

    Returns
    -------
    tuple
        (zeros: ndarray, unstable: list of complex, at_infinity: bool).
    """
    from fdi_cli.numerics.zeros import invariant_zeros

    cols = [f.column for f in faults]
    z = invariant_zeros(plant.A, plant.Ef[:, cols], plant.C, plant.Ff[:, cols]) if plant.n else np.zeros(0)
    rhp = list(z[unstable_mask(z, plant.discrete, scale=1.0, zeros=True)])
    zinf = (np.linalg.matrix_rank(plant.Ff[:, cols]) if plant.Ff.size else 0) < len(cols)
    return z, rhp, zinf


def constant_weight_optimum(plant, faults, w, nw) -> float | None:
    """The optimum of the OFIP in closed form when Thm 14.5 decides it, else None.

    With a constant weighting W = w I (no weighting states) and Ḡ_f having a zero z₀ in the closed unstable
    region (direction v: Ḡ_f(z₀) v = 0) or at ∞ (rank F_f < k_f), every R ∈ RH∞ gives (W − RḠ_f)(z₀) v = w v,
    so ‖[W − RḠ_f, ρRḠ_d]‖∞ ≥ |w| (maximum modulus; Ding 2008, Thm 14.5), and R = 0 attains |w|: the optimum is
    γ* = |w|. The filter LMI's infimum then lies on the boundary of its strict feasible set (the solvers fail or
    return inaccurate points near it), so the design does not minimise γ but takes γ ≤ |w| (1 + relax) directly.

    Parameters
    ----------
    plant : Plant
    faults : list
        The identified additive faults.
    w : tuple
        The weighting (num, den).
    nw : int
        Its number of states.

    Returns
    -------
    float or None
        |w|, or None when the zeros do not decide the optimum.
    """
    _, rhp, zinf = fault_zeros(plant, faults)
    if nw or not (rhp or zinf):
        return None
    return float(abs(tf_value(w, np.array([1.0]))[0]))


def optimal_notes(plant, gen, faults, w, nw, method):
    """Zeros of Ḡ_f (Thm 14.5 warning), the weighting plot data and the pass band of w."""
    from fdi_cli.model.internal import internal_form

    cols = [f.column for f in faults]
    ts = _ts(plant)
    z, rhp, zinf = fault_zeros(plant, faults)
    checks = {"rhp_zeros_Gf": [[float(v.real), float(v.imag)] for v in rhp], "zeros_at_infinity": bool(zinf)}
    warnings = []
    if (rhp or zinf) and nw == 0:
        warnings.append(f"{method}: Ḡ_f has {'unstable' if plant.discrete else 'closed-RHP'} zeros "
                        f"{np.round(rhp, 4).tolist()}" + (" and zeros at ∞" if zinf else "")
                        + ": with a constant weighting min ‖W − RḠ_f‖ ≥ |w| (Ding 2008, Thm 14.5: R = 0 optimal "
                        "without disturbance); give a frequency weighting")
    warnings += dc_zero_warnings(plant, faults, method, w, z)
    om = freq_grid(ts, 200)
    form = internal_form(plant, gen)
    fs = form.slices["f"].start
    Rf = form.system.columns([fs + c for c in cols]).at_frequencies(om)
    wv = tf_value(w, TimeDomain(ts).boundary_points(om))
    mats = {f"weighting_data_{f.name}": np.vstack([om, wv.real, wv.imag, Rf[:, j, j].real, Rf[:, j, j].imag])
            for j, f in enumerate(faults)}
    band = _band(om, np.abs(wv), np.max(np.abs(wv)) / np.sqrt(2))
    what = "f itself" if nw == 0 else f"f filtered by w, pass band ≈ {band} rad/s"
    return checks, warnings, mats, what


def design_optimal(plant, opts):
    """Ding 2008, (14.19)/(14.26) with the disturbance: min ‖[W − RḠ_f, ρRḠ_d]‖∞, full-order H∞ filter LMI
    (BRL, Lemma 7.8) on the plant augmented by W(s) = w(s) I [formulation not in the book]. Discrete plants:
    the same LMI on the bilinear image of the generalised plant (= the discrete BRL), R mapped back. The LMI is
    solved in the plant's coordinates and, if that fails, again in conditioned coordinates
    (:func:`~fdi_cli.design.identification.filter_lmi.conditioned_coordinates`)."""
    from fdi_cli.design.identification.filter_lmi import conditioned_coordinates, hinf_filter_lmi
    from fdi_cli.design.optimal.unified import fdf_generator

    method = OPT
    faults, L0, how, rho, w, nw, aug = optimal_setup(plant, opts, method)
    m, kf = plant.m, len(faults)
    ts = _ts(plant)
    Gc = ss_to_design_domain(SS(aug["A"], aug["B"], np.vstack([aug["Cz"], aug["Cy"]]),
                                np.vstack([aug["Dz"], aug["Dy"]]), ts))
    known = constant_weight_optimum(plant, faults, w, nw)
    relax = float(opts.get("relax") or 1e-3)
    failed = None
    for coords in ("plant", "conditioned"):
        A, B, C, a = (Gc.A, Gc.B, Gc.C, 1.0) if coords == "plant" else conditioned_coordinates(Gc.A, Gc.B, Gc.C)
        try:
            Rh, gstar, bound = hinf_filter_lmi(SS(A, B, C, Gc.D), kf, known, relax)
            R = ss_from_design_domain(SS(a * Rh.A, np.sqrt(a) * Rh.B, np.sqrt(a) * Rh.C, Rh.D), ts)
            gen = series(fdf_generator(plant, L0, np.eye(m)), R)
            # independent index: compose the exported generator with the plant
            index = optimal_index(plant, gen, faults, w, rho)
            if index > bound * (1 + 1e-5) + 1e-7:
                raise NumericsError(f"{method}: achieved index {index:.6g} exceeds the LMI bound {bound:.6g}")
            break
        except NumericsError as exc:
            if failed is not None:
                raise NumericsError(f"{failed}; in conditioned coordinates: {exc}") from None
            failed = exc
    zchecks, warnings, mats, what = optimal_notes(plant, gen, faults, w, nw, method)
    checks = {"formulation": "min_R ‖[w I − R Ḡ_f, ρ R Ḡ_d]‖∞ (H∞, full-order filter LMI"
              + (" on the bilinear image z = (1 + s)/(1 − s))" if ts else ")"), "rho": rho,
              "weighting": [w[0].tolist(), w[1].tolist()], "lmi_optimum": gstar, "lmi_bound": bound,
              "optimum_closed_form": known is not None, "lmi_coordinates": coords,
              "claimed_index": index, "relax": relax, "fdf_gain": how, **zchecks}
    mats.update({"L0": L0, "R_A": R.A, "R_B": R.B, "R_C": R.C, "R_D": R.D})
    notes = [f"f̂ estimates W f = w f ({what}) with worst-case error ‖[W − RḠ_f, ρRḠ_d]‖∞ = {index:.6g} "
             f"(LMI optimum {gstar:.6g})",
             "full-order H∞ filter LMI with P = [[Y, Q], [Q, Q]] on the plant augmented by W [not in book; "
             "the book leaves (14.40)–(14.47) to known H∞ techniques]"]
    names = tuple(f"fhat_{f.name}" for f in faults)
    rg = ResidualGenerator(gen, method, opts, names, mats, estimates={f.name: j for j, f in enumerate(faults)})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


def optimal_error_system(plant, gen: SS, faults, w, rho: float = 1.0) -> SS:
    """[w I − R_f, −ρ R_d] of a generator composed with the plant (internal_form): inputs [f; d]."""
    from scipy.linalg import block_diag

    from fdi_cli.model.internal import internal_form

    form = internal_form(plant, gen)
    fs = form.slices["f"].start
    kf = len(faults)
    Rf = form.system.columns([fs + f.column for f in faults])
    ws = tf_to_ss(w)
    Wd = SS(block_diag(*([ws.A] * kf)) if ws.n else np.zeros((0, 0)),
            block_diag(*([ws.B] * kf)) if ws.n else np.zeros((0, kf)),
            block_diag(*([ws.C] * kf)) if ws.n else np.zeros((kf, 0)), float(ws.D[0, 0]) * np.eye(kf), gen.ts)
    E = ss_difference(Wd, Rf)
    if plant.kd:
        Rd = form.block("d")
        Ed = SS(Rd.A, Rd.B * rho, -Rd.C, -Rd.D * rho, gen.ts)
        E = SS(block_diag(E.A, Ed.A), block_diag(E.B, Ed.B), np.hstack([E.C, Ed.C]), np.hstack([E.D, Ed.D]), gen.ts)
    return E


def optimal_index(plant, gen: SS, faults, w, rho: float = 1.0) -> float:
    """‖[w I − R_f, ρ R_d]‖∞ of a generator composed with the plant (internal_form)."""
    from fdi_cli.numerics.norms import hinf_norm

    return hinf_norm(optimal_error_system(plant, gen, faults, w, rho))


# ---- registry ---------------------------------------------------------------------------------------------

WEIGHTING = F(Map({
    "num": F(Vector("numerator coefficients of w(s), highest power first")),
    "den": F(Vector("denominator coefficients of w(s), highest power first")),
    "A": F(Matrix("state-space weighting A_w")), "B": F(Matrix("B_w")), "C": F(Matrix("C_w")), "D": F(Matrix("D_w")),
}, doc="SISO frequency weighting w(s) (tf num/den or state space), applied to every fault channel"))
_FAULTS = F(List(Str(), doc="faults to identify (default: all additive faults)"))
_L = F(Matrix("FDF gain L (n x m) of the residual r = y − ŷ (default: 0 if A is stable, else the fdf gain)"))
OPTIMAL_OPTIONS = Map({"faults": _FAULTS, "weighting": WEIGHTING, "L": _L,
                       "rho": F(Num("weight ρ of the disturbance/noise channel", exclusive_minimum=0), default=1.0),
                       "relax": F(Num("relative relaxation of γ* in the conditioning stage", exclusive_minimum=0,
                                      maximum=0.1), default=1e-3)})
_TAU = F(Num("time constant τ of the factors 1/(τs+1) for zeros at ∞ (and of jω-zero poles if g has too few "
             "real poles)", exclusive_minimum=0), default=0.1)
_CONSTRAINT = {
    "gamma": F(Num("disturbance bound γ: solve the constrained problem with ‖q_i g_d,i‖∞ < γ ((14.43)/(14.45)/"
                   "(14.46)–(14.47), exact BRL LMIs over a Laguerre basis of q̄); default: unconstrained",
                   exclusive_minimum=0)),
    "basis_order": F(Num("order N of the Laguerre basis of q̄ (with gamma)", minimum=1, maximum=40, integer=True),
                     default=6),
    "basis_pole": F(Num("pole a of the Laguerre basis (s-domain, or its bilinear image for discrete plants; "
                        "default: geometric mean of the data's pole magnitudes)", exclusive_minimum=0)),
}
WEIGHTED_OPTIONS = Map({"faults": _FAULTS, "weighting": WEIGHTING, "L": _L, "tau": _TAU, **_CONSTRAINT})
SIZE_OPTIONS = Map({"faults": _FAULTS, "L": _L, "tau": _TAU, **_CONSTRAINT})


def _applies(plant):
    if not [f for f in plant.faults if f.additive]:
        return "no additive faults declared"
    return None


def _isolated_needs(method: str):
    """needs(plant, options) of the per-channel methods: the selected fault channels of the FDF (option ``L``,
    else the default gain) are isolated, the check :func:`_channels` makes before any design step."""
    def needs(plant, opts: dict) -> str | None:
        try:
            _channels(plant, _faults(plant, opts.get("faults"), method), _fdf_gain(plant, opts, method)[0], method)
        except MethodNotApplicable as exc:
            return exc.condition
        except NumericsError:  # the FDF gain itself failed: the design fails the same way, not for a structure
            return None
        return None

    return needs


METHODS = [
    Method(OPT, "Ding 2008, Secs. 14.3–14.4 ((14.19), (14.26), Thm 14.5)",
           "optimal fault identification min ‖[W(s) − RḠ_f, ρRḠ_d]‖∞ by an H∞ filter LMI (W = w(s) I)",
           OPTIMAL_OPTIONS, "additive faults, (C, A) detectable", _applies, design_optimal,
           priority=0),
    Method(WTD, "Ding 2008, Secs. 14.4–14.5 (Alg. 14.4, Alg. 14.6, Lemma 7.7)",
           "weighted fault identification per isolated channel: Nehari min ‖w̄ − q̄ḡ‖∞, q = q̄ g_o⁻¹",
           WEIGHTED_OPTIONS, "isolated fault channels (Ḡ_f permuted diagonal), weighting given",
           _applies, design_weighted, priority=0, needs_options=("weighting",), needs=_isolated_needs(WTD)),
    Method(SIZE, "Ding 2008, Sec. 14.5 (Alg. 14.5, Alg. 14.7)",
           "fault-size estimation per isolated channel: q = g_o⁻¹, f̂ = ḡ g_jω f, ‖f̂‖₂ ≈ ‖f‖₂",
           SIZE_OPTIONS, "isolated fault channels (Ḡ_f permuted diagonal)", _applies,
           design_size, priority=0, needs=_isolated_needs(SIZE)),
]
