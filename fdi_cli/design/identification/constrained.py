"""Disturbance-constrained scalar model matching of Ding 2008, Sec. 14.5: (14.40)/(14.43), (14.45) and
(14.46)–(14.47), in a formulation of the book's "known H∞ techniques" (
an LMI over a finite basis of q̄).

Problem (in the variable q̄ of the per-channel methods, q = q̄ g_o⁻¹, h = g_o⁻¹ g_d,i)::

    min_{q̄ ∈ RH∞}  ‖W − q̄ Ḡ‖∞      subject to      ‖q̄ h‖∞ < γ

* (14.45) (Alg. 14.6 step 3): W = w̄, Ḡ = ḡ (inner part of g_i).
* (14.43) (Alg. 14.5 step 2, (14.40) with w_i = g̃_i): W = Ḡ = 1, since ‖1 − q_i g_o‖∞ = ‖1 − q̄‖∞.
* (14.46)–(14.47) (Alg. 14.7 step 2): min α s.t. (1 − ‖q̄‖∞)² < α, ‖q̄ h‖∞ < γ is not convex (it asks
  ‖q̄‖∞ ≥ 1 − √α). Its convex restriction is the (14.43) problem above: |1 − ‖q̄‖∞| ≤ ‖1 − q̄‖∞ (reverse
  triangle inequality), so the solution gives α ≤ ‖1 − q̄‖∞² (both numbers are reported).

q̄ = d + c (sI − A_L)⁻¹ b_L runs over the span of a Laguerre basis of order N with pole a (A_L lower
triangular, −a on the diagonal, −2a below, b_L = √(2a)·1): every continuous-time error system is then
affine in (c, d) with a fixed state matrix, so both H∞ bounds are *exact* bounded-real-lemma LMIs
(Lemma 7.8) — no frequency grid. The optimum over the basis is an upper bound of the true optimum and
the unconstrained value (Alg. 14.4, λ) a lower bound; both are reported. Discrete plants are solved on
the bilinear image (the caller maps W, Ḡ, h; H∞ norms are invariant). Solved with
:func:`fdi_cli.numerics.lmi.solve`, re-verified, and the returned q̄ is re-checked by
:func:`fdi_cli.numerics.norms.hinf_norm`.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS, series

TRIVIAL = 1e-3  # an optimum within this fraction of ‖W‖∞ means q̄ = 0 (no identification)
BACKOFF = 1e-4  # the LMI is solved for (1 − BACKOFF)γ so that the exact norm of the result stays < γ
SANITY = 1e-3  # accepted relative excess of the recomputed index over the LMI value (solver accuracy)
PMAX = 1e4  # bound on the Lyapunov matrices (keeps the interior-point iterates well scaled)


def laguerre(order: int, pole: float):
    """(A_L, b_L) of the Laguerre network √(2a)/(s+a) ((s−a)/(s+a))^k, k = 0..N−1 (orthonormal in H2)."""
    a = float(pole)
    A = -a * np.eye(order) - 2 * a * np.tril(np.ones((order, order)), -1)
    return A, np.sqrt(2 * a) * np.ones((order, 1))


def _default_pole(*systems) -> float:
    """Geometric mean of the pole magnitudes of the data (1 if all are static)."""
    mags = np.concatenate([np.abs(s.poles()) for s in systems if s.n] or [np.zeros(0)])
    mags = mags[mags > 1e-9]
    return float(np.exp(np.mean(np.log(mags)))) if mags.size else 1.0


def _brl(A, B, C, D, P, g, cp):
    """Continuous BRL matrix (Lemma 7.8) ≺ 0 ⇔ ‖C(sI − A)⁻¹B + D‖∞ < g (A stable, P ≻ 0); C, D affine."""
    k, p = B.shape[1], D.shape[0]
    return cp.bmat([[A.T @ P + P @ A, P @ B, C.T], [B.T @ P, -g * np.eye(k), D.T], [C, D, -g * np.eye(p)]])


def constrained_matching(W, G, h: SS, gamma: float, opts: dict, method: str, name: str, lower: float = 0.0):
    """min ‖W − q̄ G‖∞ s.t. ‖q̄ h‖∞ < γ (W, G SISO tfs, h: SS 1 × k_d, all continuous time).

    Returns (q̄ as (num, den), info). Raises MethodNotApplicable when the constraint leaves only q̄ = 0
    (the optimum equals ‖W‖∞: γ too small), NumericsError when the LMI or its re-verification fails.
    """
    import cvxpy as cp

    from fdi_cli.design.identification.scalar_tf import ss_difference, ss_to_tf, tf_to_ss
    from fdi_cli.numerics.lmi import solve, sym, verify_definite
    from fdi_cli.numerics.norms import hinf_norm

    Ws, Gs = tf_to_ss(W), tf_to_ss(G)
    N = int(opts.get("basis_order") or 6)
    a = float(opts.get("basis_pole") or _default_pole(Ws, Gs, h))
    AL, bL = laguerre(N, a)
    c, d, t = cp.Variable((1, N)), cp.Variable((1, 1)), cp.Variable()
    # E1 = W − q̄ G, states [x_W; x_G; x_L];  E2 = q̄ h, states [x_h; x_L]
    nw, ng, nh = Ws.n, Gs.n, h.n
    A1 = np.block([[Ws.A, np.zeros((nw, ng + N))],
                   [np.zeros((ng, nw)), Gs.A, np.zeros((ng, N))],
                   [np.zeros((N, nw)), bL @ Gs.C, AL]])
    B1 = np.vstack([Ws.B, Gs.B, bL @ Gs.D])
    A2 = np.block([[h.A, np.zeros((nh, N))], [bL @ h.C, AL]])
    B2 = np.vstack([h.B, bL @ h.D])

    def blocks(cv, dv, stack):
        C1 = stack([Ws.C, -dv @ Gs.C, -cv])
        D1 = Ws.D - dv @ Gs.D
        C2 = stack([dv @ h.C, cv])
        return C1, D1, C2, dv @ h.D

    C1, D1, C2, D2 = blocks(c, d, cp.hstack)
    P1 = cp.Variable(A1.shape, symmetric=True)
    P2 = cp.Variable(A2.shape, symmetric=True)
    sc = max(1.0, float(np.linalg.norm(A1, 2)), float(np.linalg.norm(A2, 2)))
    g_lmi = gamma * (1 - BACKOFF)
    M1, M2 = _brl(A1, B1, C1, D1, P1, t, cp), _brl(A2, B2, C2, D2, P2, g_lmi, cp)
    cons = [P1 >> defaults["lmi_margin"] * np.eye(A1.shape[0]), P2 >> defaults["lmi_margin"] * np.eye(A2.shape[0]),
            sym(M1) << -defaults["lmi_margin"] * sc * np.eye(M1.shape[0]), sym(M2) << -defaults["lmi_margin"] * sc * np.eye(M2.shape[0]),
            P1 << PMAX * np.eye(A1.shape[0]), P2 << PMAX * np.eye(A2.shape[0])]

    def verify():
        cv, dv = np.asarray(c.value, float), np.asarray(d.value, float)
        C1v, D1v, C2v, D2v = blocks(cv, dv, np.hstack)
        out = {}
        # the objective bound is verified at t(1 + BACKOFF): the value reported is the recomputed norm anyway
        for key, A_, B_, C_, D_, P_, g_ in (("objective", A1, B1, C1v, D1v, P1, float(t.value) * (1 + BACKOFF)),
                                            ("constraint", A2, B2, C2v, D2v, P2, g_lmi)):
            Pv = (np.asarray(P_.value) + np.asarray(P_.value).T) / 2
            Mv = np.block([[A_.T @ Pv + Pv @ A_, Pv @ B_, C_.T], [B_.T @ Pv, -g_ * np.eye(B_.shape[1]), D_.T],
                           [C_, D_, -g_ * np.eye(D_.shape[0])]])
            out[key] = verify_definite(Mv, f"{method} (14.40)–(14.47) BRL ({key})", -1,
                                       scale=max(1.0, float(np.linalg.norm(Mv, 2))))
        return out

    what = f"{method}: disturbance-constrained matching for {name} (Ding 2008, (14.40)–(14.47); BRL Lemma 7.8)"
    # IPM before SCS: at small γ (1e-5, Ex. 14.2 with a disturbance) Clarabel 0.11 stops with a SolverError and
    # SCS's point fails the verification, while fdi's interior-point method solves it
    res = solve(cp.Minimize(t), cons, solvers=("CLARABEL", "IPM", "SCS"), what=what, verify=verify)
    qs = SS(AL, bL, np.asarray(c.value, float), np.asarray(d.value, float))
    qbar = ss_to_tf(qs)
    index = hinf_norm(ss_difference(Ws, series(Gs, qs)))
    dist = hinf_norm(series(h, qs))
    w_inf = hinf_norm(Ws)
    if dist >= gamma:
        raise NumericsError(f"{what}: the returned q̄ violates ‖q̄ g_o⁻¹ g_d‖∞ < γ ({dist:.6g} ≥ {gamma:g})")
    if index > float(t.value) * (1 + SANITY) + 1e-9:
        raise NumericsError(f"{what}: recomputed ‖W − q̄Ḡ‖∞ = {index:.6g} exceeds the LMI bound {float(t.value):.6g}")
    if index >= w_inf * (1 - TRIVIAL):
        raise MethodNotApplicable(method, f"for {name} the disturbance constraint ‖q̄ g_o⁻¹ g_d‖∞ < γ = {gamma:g} "
                                  f"leaves only q̄ ≈ 0: the optimum {index:.6g} equals ‖W‖∞ = {w_inf:.6g} (no "
                                  "identification; increase γ, Ding 2008, (14.40)–(14.47))")
    info = {"problem": "(14.45)" if method == "fid-weighted" else "(14.43); convex restriction of (14.46)–(14.47)",
            "gamma": gamma, "gamma_lmi": g_lmi, "lmi_value": float(t.value), "index": index, "disturbance_gain": dist,
            "unconstrained_lower_bound": lower, "basis_order": N, "basis_pole": a, "solver": res.solver,
            "lmi_margins": res.checks}
    if method != "fid-weighted":
        qinf = hinf_norm(qs)
        info.update({"alpha": (1 - qinf) ** 2, "alpha_bound": index ** 2, "qbar_hinf": qinf})
    return qbar, info
