"""Least-order rows of a nullspace basis, realised directly in state space (no polynomial coefficients).

The basis N(λ) of :func:`fdi_cli.numerics.nullspace.nullspace_basis` is the output-estimation error of
the d-free subsystem: ρ = C̄ ε, ε' = Ā ε (+ fault terms), (Ā, C̄) observable with observability indices
ν_i (the row degrees of a minimal basis). A scalar residual of order k is a reduced-order (Luenberger)
observer of that subsystem (Ding 2008, Sec. 5.5.1, the Luenberger equations (5.30)–(5.31), (5.38), applied here
to the d-free subsystem instead of the plant):

    T Ā − A_k T = L C̄,   v C̄ = w T,                                                    (*)

with A_k (k × k, the chosen stable poles) and w (1 × k, (A_k, w) observable) fixed, and (T, L, v)
unknown. Then ξ' = A_k ξ + L ρ estimates T ε, r = v ρ − w ξ is decoupled, and with ζ = ξ + T z the
realisation of order k from [u; y] is

    ζ' = A_k ζ + (T B_z + L D_ρ) [u; y],   r = −w ζ + v D_ρ [u; y];
    fault transfer  r_f(λ) = v H_f − w (λ − A_k)⁻¹ (L H_f − T G_f),   (G_f, H_f) = (T_x E_f − K F_f, Y_a F_f).

The solutions of (*) correspond one to one to the polynomial rows of degree ≤ k of the basis (residuals
of order ≤ k with denominator det(λ − A_k)), so their number is D_k = Σ_{ν_i ≤ k} (k − ν_i + 1), and the
least k is the smallest basis degree at which every required fault is seen (Varga 2017, Sec. 5.2: a row
of degree < ν_i cannot use N_i). With A_k block diagonal, (*) is solved block by block
(:func:`row_equations_null`: one linear solve per pole, then one SVD of n_r × (k + 1) q); the residual is
realised with that A_k (normal up to the 2 × 2 blocks), no polynomial coefficients, no partial fractions.

Where the accuracy went before: the previous route formed the monomial coefficients of the polynomial
row (block-Toeplitz null vectors) and realised it from partial fractions at a Butterworth set on one
circle; its decoupling fell with the degree (2.5e-15 at degree 2, 1.5e-8 at 14, 7.3e-7 at 19). Two causes,
measured separately on random plants at degree 19: the coefficients (a state-space solution of (*) with
the same poles, one SVD of the whole Kronecker system: 8e-9 instead of 1.7e-7) and, dominant, the poles:
on one circle against modes spread over decades, the row is small against its own terms (3e-7 with the
block solution below).
Poles spread like the basis modes (:func:`spread_poles`) give 7e-13 and larger fault gains.

Among the D_k-dimensional space of rows the one that maximises the smallest fault gain is chosen
(:func:`fdi_cli.numerics.maximin.maximin_quadratic`; Ding 2008 leaves the choice free): the gain of
fault j is |r_fj(λ₀)| at the strong points λ₀ (or ‖r_fj‖ over random probe points when none are asked),
the fault column normalised to ‖[E_f; F_f]_j‖ = 1, relative to the generator's size
(Σ_p ‖Q(p)‖²_F)^{1/2} at the probe points p.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fdi_cli.errors import PoleError
from fdi_cli.numerics.nullspace import SENSITIVITY_FLOOR, NullspaceBasis, stable_basis
from fdi_cli.numerics.statespace import SS

#: number of random probe points for the fault visibility and the generator size
PROBE_POINTS = 4


@dataclass
class Row:
    system: SS  # [u; y] → r (one output)
    order: int
    fault_gain: np.ndarray  # relative fault gain per required fault (probe points)
    strong_gain: np.ndarray  # relative |r_f(λ0)| per required fault and point (empty if not asked)
    null_gap: float  # σ kept / σ dropped of the row equations' null space
    degree_table: list
    maximin: dict = field(default_factory=dict)


def _mirror(z: complex, pair: bool, discrete: bool) -> complex:
    """The stable pole standing for mode z (imaginary part ≥ 0): continuous 1.1 (−max(|Re z|, 0.1|z|, 0.01)
    + j|Im z|); discrete r e^{j arg z} with r = 0.95 min(|z|, 1/|z|)^1.1 (in [1e-3, 0.99])."""
    if discrete:
        mag = abs(z)
        r = min(0.95 * max(min(mag, 1.0 / mag) if mag > 0 else 0.0, 1e-3) ** 1.1, 0.99)
        return complex(r * np.exp(1j * np.angle(z))) if pair else complex(math.copysign(r, z.real))
    return 1.1 * complex(-max(abs(z.real), 0.1 * abs(z), 0.01), abs(z.imag) if pair else 0.0)


def spread_poles(Ah, k: int, discrete: bool = False) -> np.ndarray:
    """k distinct stable poles spread like the basis' own modes: the stable mirror of eigenvalues z of Â
    (:func:`_mirror`) picked at evenly spaced quantiles of their magnitudes (conjugate pairs kept together;
    real poles beyond the largest magnitude, or near 0 in discrete time, complete the count). The factors
    1.1 / 0.95 keep the poles off the modes (the row equations stay regular). With all poles on one circle
    instead, a degree-k row is small against its own terms over the spread of the modes: on random plants
    its decoupling fell to 3e-7 and its smallest fault gain to 8e-6 at degree 19, against 7e-13 and 0.05 here.

    Parameters
    ----------
    Ah : ndarray
        The scaled basis matrix Â = Ā/α.
    k : int
        Number of poles.
    discrete : bool
        Discrete time (poles inside the unit circle).

    Returns
    -------
    ndarray
        Complex poles (scaled), shape (k,), in conjugate pairs.
    """
    if k == 0:
        return np.zeros(0, complex)
    ev = np.linalg.eigvals(Ah)
    reps = ev[ev.imag >= -1e-9 * np.maximum(np.abs(ev), 1.0)]
    reps = reps[np.argsort(np.abs(reps))]
    pos = np.linspace(0.0, 1.0, reps.size) if reps.size > 1 else np.zeros(1)
    near = np.abs(pos[:, None] - np.linspace(0.0, 1.0, k)[None, :]).min(axis=1)
    rmax = max(float(np.abs(ev).max(initial=1.0)), 1.0)
    cands = []
    for i in np.argsort(near, kind="stable"):
        z = reps[i]
        pair = bool(abs(z.imag) > 1e-9 * max(abs(z), 1.0))
        cands.append((_mirror(z, pair, discrete), pair))
    cands += [(complex(0.02 * j if discrete else -1.1 * (1.1 + 0.1 * j) * rmax), False) for j in range(1, k + 1)]
    chosen, used = [], 0
    for c, pair in cands:
        if used + (2 if pair else 1) > k:
            continue
        while any(abs(c - d) < 1e-6 * max(abs(d), 1.0) for d in chosen):
            c = c * (0.99 if discrete else 1.01)  # separate repeated modes
        chosen.append(c)
        used += 2 if pair else 1
        if used == k:
            break
    out = []
    for c in chosen:
        out += [c, np.conj(c)] if c.imag else [c]
    return np.array(out, complex)


def pole_pair(poles) -> tuple[np.ndarray, np.ndarray]:
    """(A_k, w): A_k real block diagonal with the given distinct poles (1 × 1 blocks for real poles,
    [[a, b], [−b, a]] for a ± jb), w = 1 on the first state of every block, so (A_k, w) is observable.

    Parameters
    ----------
    poles : array_like
        k distinct poles, complex ones in conjugate pairs.

    Returns
    -------
    tuple
        (A_k : ndarray, k × k; w : ndarray, k).

    Raises
    ------
    PoleError
        If poles repeat or a complex pole has no conjugate.
    """
    p = np.asarray(poles, complex).ravel()
    k = p.size
    if k and np.min(np.abs(p[:, None] - p[None, :]) + np.eye(k) * 1e300) < 1e-8 * max(np.abs(p).max(), 1e-300):
        raise PoleError("the poles of a row must be distinct")
    Ak, w = np.zeros((k, k)), np.zeros(k)
    done = np.zeros(k, bool)
    i0 = 0
    for i in range(k):
        if done[i]:
            continue
        w[i0] = 1.0
        if abs(p[i].imag) <= 1e-12 * max(abs(p[i]), 1.0):
            Ak[i0, i0] = p[i].real
            done[i], i0 = True, i0 + 1
            continue
        j = [jj for jj in range(k) if not done[jj] and jj != i and abs(p[jj] - p[i].conj()) < 1e-9 * max(abs(p[i]), 1)]
        if not j:
            raise PoleError("complex poles must come in conjugate pairs")
        done[i] = done[j[0]] = True
        a_, b_ = p[i].real, abs(p[i].imag)
        Ak[i0:i0 + 2, i0:i0 + 2] = [[a_, b_], [-b_, a_]]
        i0 += 2
    return Ak, w


def row_equations_null(Ah, Cs, Ak, w, dim: int):
    """The ``dim`` solutions (T, L, v) of T Â − A_k T − L Ĉ = 0, v Ĉ − w T = 0 (module docstring, (*)).

    A_k is block diagonal (:func:`pole_pair`), so the rows T_b of each block follow from its rows L_b by one
    linear solve of T_b Â − A_b T_b = L_b Ĉ (regular: the poles are not modes of Â); what is left is
    v Ĉ = Σ_b w_b T_b(L_b), n_r equations in (k + 1) q unknowns (L, v), solved by one SVD with unit columns.

    Parameters
    ----------
    Ah : ndarray
        Scaled Ā, n_r × n_r.
    Cs : ndarray
        Scaled C̄, q × n_r.
    Ak : ndarray
        k × k, block diagonal with 1 × 1 and 2 × 2 blocks.
    w : ndarray
        k.
    dim : int
        Dimension of the solution space (from the basis degrees).

    Returns
    -------
    tuple
        (T : (dim, k, n_r), L : (dim, k, q), v : (dim, q) — each solution of unit norm in (L, v);
        gap : σ kept / σ dropped of the reduced equations).
    """
    nr, q, k = Ah.shape[0], Cs.shape[0], Ak.shape[0]
    blocks, i = [], 0
    while i < k:
        b = 2 if i + 1 < k and Ak[i + 1, i] != 0 else 1
        blocks.append((i, b))
        i += b
    maps, cols = [], []
    for i0, b in blocks:  # vec(T_b) = X_b vec(L_b) (row-major vectorisation)
        S = np.kron(np.eye(b), Ah.T) - np.kron(Ak[i0:i0 + b, i0:i0 + b], np.eye(nr))
        X = np.linalg.solve(S, np.kron(np.eye(b), Cs.T))
        maps.append(X)
        cols.append(-np.kron(w[None, i0:i0 + b], np.eye(nr)) @ X)
    M = np.hstack(cols + [Cs.T])
    nu = M.shape[1]
    if M.shape[0] == 0:
        Y, gap = np.eye(nu)[:dim], np.inf
    else:
        cn = np.linalg.norm(M, axis=0)
        cn = np.where(cn > 0, cn, 1.0)
        _, sv, Vt = np.linalg.svd(M / cn, full_matrices=True)
        Y = Vt[nu - dim:] / cn
        sv = np.concatenate([sv, np.zeros(nu - sv.size)])
        kept, dropped = sv[nu - dim - 1] if nu > dim else np.inf, sv[nu - dim]
        gap = float(kept / dropped) if dropped > 0 else np.inf
    Y = Y / np.maximum(np.linalg.norm(Y, axis=1, keepdims=True), 1e-300)
    L, v = Y[:, :k * q].reshape(dim, k, q), Y[:, k * q:]
    T = np.zeros((dim, k, nr))
    for (i0, b), X in zip(blocks, maps):
        T[:, i0:i0 + b] = (L[:, i0:i0 + b].reshape(dim, b * q) @ X.T).reshape(dim, b, nr)
    return T, L, v, gap


def _probe_points(rng, discrete: bool) -> np.ndarray:
    """Scaled probe points λ̂: around the unit circle of the time scale (continuous) or near |z| = 1."""
    if discrete:
        return np.exp(1j * rng.uniform(0.1, np.pi - 0.1, PROBE_POINTS)) * rng.uniform(0.8, 1.2, PROBE_POINTS)
    return rng.uniform(0.5, 2.0, PROBE_POINTS) * np.exp(1j * rng.uniform(0.2, 1.4, PROBE_POINTS))


def _responses(sol, Ak, w, fault, Bq, pts):
    """Per solution i and point: fault responses g (dim, k_f, N) and generator responses Q (dim, N, k_u + m),
    in scaled terms (module docstring)."""
    T, L, v = sol
    Gs, Hs = fault
    Bs, Ds = Bq
    dim, k = T.shape[0], Ak.shape[0]
    g = np.zeros((dim, Hs.shape[1], len(pts)), complex)
    Q = np.zeros((dim, len(pts), Ds.shape[1]), complex)
    for ip, lam in enumerate(pts):
        wR = np.linalg.solve((lam * np.eye(k) - Ak).T, w) if k else np.zeros(0)
        for i in range(dim):
            g[i, :, ip] = v[i] @ Hs - (wR @ (L[i] @ Hs - T[i] @ Gs) if k else 0.0)
            Q[i, ip] = v[i] @ Ds - (wR @ (T[i] @ Bs + L[i] @ Ds) if k else 0.0)
    return g, Q


def least_order_row(ns: NullspaceBasis, Ef, Ff, strong_points=(), poles=None, seed: int = 0) -> Row | None:
    """The least-order scalar residual of the basis that sees every fault column of (E_f, F_f), the most
    fault-sensitive one of that order (module docstring; Varga 2017, Sec. 5.2).

    Parameters
    ----------
    ns : NullspaceBasis
        The basis.
    Ef : ndarray
        Fault input matrix, n × k_f.
    Ff : ndarray
        Fault feedthrough, m × k_f.
    strong_points : sequence of complex
        Points λ₀ (real time) where every fault must be seen.
    poles : array_like, optional
        Real-time poles; the first k are used for order k (default :func:`spread_poles`).
    seed : int
        Seed of the probe points.

    Returns
    -------
    Row or None
        The residual row, or None if no degree works.

    Raises
    ------
    PoleError
        If fewer poles than the order are given, or they repeat.
    """
    q, nr = ns.q, ns.order
    if q == 0:
        return None
    if q == 1 and nr:  # one basis row: it is the least-order residual; stabilise it by injection
        return _single_row(ns, Ef, Ff, strong_points, poles)
    a, discrete = ns.alpha, ns.ts is not None
    cn = np.linalg.norm(np.vstack([Ef, Ff]), axis=0)
    c = np.where(cn > 0, 1.0 / np.where(cn > 0, cn, 1.0), 1.0)
    Gf, Hf = ns.fault_input(Ef * c[None, :], Ff * c[None, :])
    cs = max(float(np.linalg.norm(ns.Cbar, 2)), 1e-300) if nr else 1.0
    Ah, Cs = ns.Abar / a, ns.Cbar / cs
    fault, Bq = (Gf / a, Hf / cs), (ns.Bz / a, ns.Drho / cs)
    probe = _probe_points(np.random.default_rng(seed), discrete)
    lam0 = np.asarray(strong_points, complex) / a
    table = []
    for k in sorted(set(ns.degrees)):
        dim = sum(k - nu + 1 for nu in ns.degrees if nu <= k)
        if poles is not None:
            pol = np.asarray(poles, complex) / a
        else:
            pol = spread_poles(Ah, k, discrete)
        if pol.size < k:
            raise PoleError(f"the least-order residual has order {k}: give at least {k} poles, got {pol.size}")
        Ak, w = pole_pair(pol[:k])
        T, L, v, gap = row_equations_null(Ah, Cs, Ak, w, dim)
        gp, Q = _responses((T, L, v), Ak, w, fault, Bq, probe)
        gs, _ = _responses((T, L, v), Ak, w, fault, Bq, lam0)
        # fault gains relative to the generator's size (a fault the rows annihilate: rounding level)
        qn = max(float(np.linalg.norm(Q)), 1e-300)
        vis = np.linalg.norm(gp, axis=(0, 2)) / qn
        # "toeplitz_gap": the key of the former route's gap, kept (same value) for the JSON contract
        entry = {"degree": k, "null_dim": dim, "null_gap": gap, "toeplitz_gap": gap,
                 "min_fault_gain": float(vis.min(initial=np.inf))}
        table.append(entry)
        if np.any(vis <= SENSITIVITY_FLOOR):
            continue
        from fdi_cli.numerics.maximin import maximin_combination

        h, info = maximin_combination(gs if lam0.size else gp, Q, "|r_f(λ0)|" if lam0.size else
                                      "‖r_f‖ at the probe points")
        qh = max(float(np.linalg.norm(np.tensordot(h, Q, 1))), 1e-300)
        seen = np.linalg.norm(np.tensordot(h, gp, 1), axis=1) / qh
        strong = np.abs(np.tensordot(h, gs, 1)) / qh
        entry["min_fault_gain"] = float(min(seen.min(initial=np.inf), strong.min(initial=np.inf)))
        if np.any(seen <= SENSITIVITY_FLOOR) or np.any(strong <= SENSITIVITY_FLOOR):
            continue
        Th, Lh, vh = np.tensordot(h, T, 1), np.tensordot(h, L, 1), h @ v
        # real time: A = α Â_k, B = T B_z + (α/c_s) L̂ D_ρ, C = −w, D = (v̂/c_s) D_ρ
        sysr = SS(a * Ak, Th @ ns.Bz + (a / cs) * (Lh @ ns.Drho) if k else np.zeros((0, ns.Drho.shape[1])),
                  -w[None, :], (vh / cs)[None, :] @ ns.Drho, ns.ts)
        info["probe_points"] = [complex(z) for z in probe * a]
        return Row(sysr, k, seen, strong, gap, table, info)
    return None


def _single_row(ns: NullspaceBasis, Ef, Ff, strong_points, poles) -> Row | None:
    """The whole (one-row) basis stabilised by injection (:func:`stable_basis`; the first n_r of
    ``poles``, else the Riccati gain), if it sees every fault (and at every strong point)."""
    nr = ns.order
    if poles is not None:
        poles = np.asarray(poles, complex)
        if poles.size < nr:
            raise PoleError(f"the least-order residual has order {nr}: give at least {nr} poles, got {poles.size}")
        poles = poles[:nr]
    sysr, L, _ = stable_basis(ns, poles)
    G, H = ns.fault_input(Ef, Ff)
    Ga, Ha = ns.fault_input_size(Ef, Ff)
    Acl = ns.Abar - L @ ns.Cbar
    rng = np.random.default_rng(0)
    probe = ns.alpha * rng.uniform(0.5, 2.0, 4) * np.exp(1j * rng.uniform(0.2, 1.4, 4))
    gains = []
    for pts in (probe, np.asarray(strong_points, complex)):
        out = np.zeros((Ef.shape[1], len(pts)))
        for i, p in enumerate(pts):
            CR = ns.Cbar @ np.linalg.inv(p * np.eye(nr) - Acl)
            den = np.linalg.norm(CR, 2) * (np.linalg.norm(Ga, axis=0) + np.linalg.norm(L, 2) * np.linalg.norm(Ha, axis=0)) \
                + np.linalg.norm(Ha, axis=0)
            out[:, i] = np.abs(CR @ (G - L @ H) + H)[0] / np.maximum(den, 1e-300)
        gains.append(out)
    seen, strong = gains[0].max(axis=1), gains[1]
    if np.any(seen <= SENSITIVITY_FLOOR) or np.any(strong <= SENSITIVITY_FLOOR):
        return None
    return Row(sysr, nr, seen, strong, np.inf, [{"degree": nr, "null_dim": 1, "route": "injection"}],
               {"note": "one basis row: nothing to choose"})


__all__ = ["PROBE_POINTS", "Row", "least_order_row", "pole_pair", "row_equations_null", "spread_poles"]
