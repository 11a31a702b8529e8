"""Left nullspace bases of [G_u G_d; I 0] by orthogonal reductions, and their stable, least-order rows.

Source: the nullspace method of A. Varga, *Solving Fault Diagnosis Problems* (Springer 2017, Ch. 5 and
Sec. 7.4–7.5 / 10.3): every residual generator is Q(λ) = M(λ) N(λ) with N(λ) a minimal proper basis of
the left nullspace of [G_u G_d; I 0], whose row degrees are the left Kronecker indices of the system
pencil [A − λI, E_d; C, F_d]; a least-order scalar residual combines the basis rows of smallest degree.
The computation here is the observer ("dual") form of that reduction, written for fdi:

1. **d-free subsystem** (:func:`nullspace_basis`). On the balanced, time-scaled data the recursion
   alternates two orthogonal compressions. (a) An SVD of the current feedthrough F of the unknown input
   splits the current outputs into d-free rows and rows that determine part of the unknown input; that
   part is eliminated by an output injection. (b) An SVD of the remaining unknown-input matrix E splits
   the state into a part the unknown input drives with full rank (it becomes the next unknown input,
   its C-block the next feedthrough) and its orthogonal complement (the next state). The recursion
   stops when E = 0. What is left is a state T x (T with orthonormal rows) and outputs Y_a y
   (orthonormal rows) whose evolution does not depend on d: T[A E_d] = Ā T[I 0] + K[C F_d],
   Y_a[C F_d] = [C̄ T 0] (Ding 2008, Alg. 6.6 computes the same supremal subspace by a dual Wonham
   recursion). The unobservable part of (Ā, C̄) — the invariant zeros of (A, E_d, C, F_d) — is split off
   by the observability staircase (SLICOT AB01ND on the dual pair); the block sizes of that staircase
   give the observability indices of (Ā, C̄), i.e. the row degrees ν_i of a minimal basis (rows of
   degree 0 are the d-free output combinations with Y_a C = 0).
   The basis is N(λ) = Y_a[−D, I] − C̄(λI − Ā)⁻¹[TB − KD, K] acting on [u; y]; the estimation error
   ε = T x − z obeys ε' = Ā ε + (T E_f − K F_f) f and ρ = C̄ ε + Y_a F_f f.
2. **stable realisation** (:func:`stable_basis`): output injection z' = (Ā − L C̄) z + … (the residual
   space is unchanged, Q = M_L N), L by pole placement or, by default, a filter-Riccati gain.
3. **least-order rows** (:mod:`fdi_cli.numerics.nullspace_rows`): the smallest basis degree at which
   every required fault is seen, realised directly in state space from the Luenberger conditions of the
   d-free subsystem (no polynomial coefficients, no partial fractions).

Every result is checked by composing the exported generator with the plant at test points
(:func:`decoupling_error`), independently of the identities used to build it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fdi_cli.errors import PoleError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import is_stable
from fdi_cli.numerics.statespace import SS

#: a fault counts as seen when its relative gain (same measure) exceeds this
SENSITIVITY_FLOOR = 1e-6


@dataclass
class NullspaceBasis:
    """Left nullspace basis N(λ) of [G_u G_d; I 0] as a system [u; y] → ρ (real time, original units).

    z' = Ā z + B_z [u; y],  ρ = −C̄ z + D_ρ [u; y];  ε = T x − z obeys ε' = Ā ε + (T E_f − K F_f) f.
    ``degrees`` are the row degrees of a minimal basis (left Kronecker indices), ascending.
    """

    Abar: np.ndarray
    K: np.ndarray  # y-gain of z
    T: np.ndarray  # (n_r × n), original state coordinates
    Ya: np.ndarray  # (q × m), original outputs
    Cbar: np.ndarray  # (q × n_r)
    Bz: np.ndarray  # [TB − KD, K]
    Drho: np.ndarray  # [−Y_a D, Y_a]
    degrees: tuple[int, ...]
    alpha: float  # time scale (1 for discrete plants)
    ts: float | None
    zeros: np.ndarray  # invariant zeros of (A, E_d, C, F_d) removed with the unobservable part
    checks: dict = field(default_factory=dict)

    @property
    def q(self) -> int:
        return self.Ya.shape[0]

    @property
    def order(self) -> int:
        return self.Abar.shape[0]

    def system(self) -> SS:
        """The (not necessarily stable) basis realisation [u; y] → ρ."""
        return SS(self.Abar, self.Bz, -self.Cbar, self.Drho, self.ts)

    def fault_input(self, Ef: np.ndarray, Ff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T E_f − K F_f, Y_a F_f): how faults enter ε and ρ."""
        return self.T @ Ef - self.K @ Ff, self.Ya @ Ff

    def fault_input_size(self, Ef: np.ndarray, Ff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(|T||E_f| + |K||F_f|, |Y_a||F_f|): the same terms without cancellation, the scale against
        which a fault's entry is judged (a fault in the decoupled span cancels to rounding level)."""
        return np.abs(self.T) @ np.abs(Ef) + np.abs(self.K) @ np.abs(Ff), np.abs(self.Ya) @ np.abs(Ff)


# ---- step 1: the d-free subsystem ------------------------------------------------------------------

def _svd(M):
    if M.size == 0:
        return np.eye(M.shape[0]), np.zeros(0), np.eye(M.shape[1])
    return np.linalg.svd(M, full_matrices=True)


def _norm2(*Ms) -> float:
    return max([float(np.linalg.norm(M, 2)) for M in Ms if M.size] + [0.0])


def _dfree_recursion(A, E, C, F, rtol):
    """The alternating F-row / E-column compressions (module docstring, step 1). Returns
    (A_c, C_c, T, Y, dims): T x evolves d-free with outputs Y y = C_c T x (plus injected terms)."""
    n, m = A.shape[0], C.shape[0]
    T, Y = np.eye(n), np.eye(m)
    Ac, Ec, Cc, Fc = A, E, C, F
    dims = [n]
    while True:
        if Fc.shape[1] and Cc.shape[0]:
            U, s, Vt = _svd(Fc)
            r = int(np.sum(s > rtol * max(_norm2(Cc, Fc), 1e-300)))
            if r:
                V1, V2 = Vt[:r].T, Vt[r:].T
                # the part V1ᵀd = S1⁻¹ U1ᵀ(y − C_c x) of the unknown input is known: inject it
                Ac = Ac - (Ec @ V1) @ ((U[:, :r].T @ Cc) / s[:r, None])
                Ec = Ec @ V2
            Cc, Y = U[:, r:].T @ Cc, U[:, r:].T @ Y
        if Ec.shape[1] == 0 or Ac.shape[0] == 0:
            break
        X, se, _ = _svd(Ec)
        rho = int(np.sum(se > rtol * max(_norm2(Ac, Ec), 1e-300)))
        if rho == 0:
            break
        X1, X2 = X[:, :rho], X[:, rho:]
        Ac, Ec, Cc, Fc = X2.T @ Ac @ X2, X2.T @ Ac @ X1, Cc @ X2, Cc @ X1
        T = X2.T @ T
        dims.append(Ac.shape[0])
    return Ac, Cc, T, Y, dims


def _observable_split(Ac, Cc, rtol):
    """Observability staircase of (A_c, C_c) (SLICOT AB01ND on the dual pair): (Z1 observable basis,
    Z2 its complement, block sizes)."""
    nc = Ac.shape[0]
    if nc == 0:
        return np.zeros((0, 0)), np.zeros((0, 0)), []
    rn = np.linalg.norm(Cc, axis=1)
    Cu = Cc[rn > rtol * max(rn.max(initial=0.0), 1e-300)]
    if Cu.shape[0] == 0:
        return np.zeros((nc, 0)), np.eye(nc), []
    Cu = Cu / np.linalg.norm(Cu, axis=1)[:, None]
    from slycot import ab01nd

    tol = rtol * float(np.linalg.norm(np.vstack([Ac, Cu])))
    _, _, no, indcon, nblk, Z, _ = ab01nd(nc, Cu.shape[0], Ac.T.copy(), Cu.T.copy(), jobz="I", tol=tol)
    Z = np.asarray(Z)
    return Z[:, :no], Z[:, no:], [int(b) for b in np.asarray(nblk)[:indcon]]


def _degrees(blocks, q) -> tuple[int, ...]:
    """Observability indices from the staircase block sizes p_1 ≥ p_2 ≥ …: #{ν_i ≥ j} = p_j; the
    q − p_1 remaining rows have degree 0."""
    p1 = blocks[0] if blocks else 0
    dyn = [sum(1 for b in blocks if b > i) for i in range(p1)]
    return tuple(sorted([0] * (q - p1) + dyn))


def _scaling(A, B, C, E, F, discrete):
    """Balanced, time-scaled, row/column-normalised data for the rank decisions."""
    from fdi_cli.numerics.zeros import system_balance

    n = A.shape[0]
    Ab, _, Cb, t = system_balance(A, np.hstack([B, E]) if n else B, C)
    if discrete or n == 0:
        alpha = 1.0
    else:
        rho = float(np.max(np.abs(np.linalg.eigvals(Ab))))
        alpha = rho if np.isfinite(rho) and rho > 0 else max(float(np.linalg.norm(Ab, 2)), 1.0)
    Eb = E / t[:, None] if n else E
    cn = np.linalg.norm(np.vstack([Eb, F]), axis=0)
    c = np.where(cn > 0, 1.0 / np.where(cn > 0, cn, 1.0), 1.0)
    rn = np.linalg.norm(np.hstack([Cb, F * c[None, :]]), axis=1)
    s = np.where(rn > 0, 1.0 / np.where(rn > 0, rn, 1.0), 1.0)
    return {"t": t, "alpha": alpha, "A": Ab / alpha, "E": Eb * c[None, :] / alpha,
            "C": Cb * s[:, None], "F": F * c[None, :] * s[:, None], "s": s}


def nullspace_basis(A, B, C, D, E, F, ts=None, rtol: float | None = None) -> NullspaceBasis:
    """Minimal left nullspace basis of [G_u G_d; I 0] for x' = Ax + Bu + E d, y = Cx + Du + F d.

    Varga 2017, nullspace method, in the observer form of the module docstring (step 1); Ding 2008,
    Alg. 6.6 computes the same supremal subspace by a dual recursion.

    Parameters
    ----------
    A : array_like
        State matrix, n × n.
    B : array_like
        Known-input matrix, n × k_u.
    C : array_like
        Output matrix, m × n.
    D : array_like
        Known-input feedthrough, m × k_u.
    E : array_like
        Unknown-input matrix, n × k_d.
    F : array_like
        Unknown-input feedthrough, m × k_d.
    ts : float, optional
        Sampling time of a discrete plant (None: continuous).
    rtol : float, optional
        Relative rank tolerance of the compressions (default ``defaults["rank_rtol"]``).

    Returns
    -------
    NullspaceBasis
        The basis [u; y] → ρ (q rows, order n_r ≤ n), its row degrees and the removed invariant zeros.
    """
    rtol = defaults["rank_rtol"] if rtol is None else float(rtol)
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    B = np.asarray(B, float).reshape(n, -1)
    C = np.asarray(C, float).reshape(-1, n)
    m = C.shape[0]
    D = np.asarray(D, float).reshape(m, B.shape[1])
    E = np.asarray(E, float).reshape(n, -1)
    F = np.asarray(F, float).reshape(m, E.shape[1])
    sc = _scaling(A, B, C, E, F, ts is not None)
    Ah, Eh, Ch, Fh = sc["A"], sc["E"], sc["C"], sc["F"]
    Ac, Cc, Tb, Y, dims = _dfree_recursion(Ah, Eh, Ch, Fh, rtol)
    Z1, Z2, blocks = _observable_split(Ac, Cc, rtol)
    zeros = np.linalg.eigvals(Z2.T @ Ac @ Z2) if Z2.size else np.zeros(0, complex)
    Tb = Z1.T @ Tb if Z1.size else np.zeros((0, n))
    Cbar = Cc @ Z1 if Z1.size else np.zeros((Y.shape[0], 0))
    nr, k = Tb.shape[0], E.shape[1]
    # [Â_bar K̂] from T[Â Ê] = Â_bar T[I 0] + K̂[Ĉ F̂] (minimum norm); verified below
    M = np.vstack([np.hstack([Tb, np.zeros((nr, k))]), np.hstack([Ch, Fh])])
    rhs = Tb @ np.hstack([Ah, Eh])
    X = np.linalg.lstsq(M.T, rhs.T, rcond=None)[0].T if nr else np.zeros((0, nr + m))
    Ahat, Khat = X[:, :nr], X[:, nr:]
    den = max(_norm2(Ah, Eh), _norm2(Khat) * _norm2(Ch, Fh), 1e-300)
    inv_res = float(np.linalg.norm(rhs - Ahat @ M[:nr] - Khat @ M[nr:], 2) / den) if nr else 0.0
    out_res = float(np.linalg.norm(np.hstack([Y @ Ch - Cbar @ Tb, Y @ Fh]), 2)) if Y.size else 0.0
    a = sc["alpha"]
    T = Tb / sc["t"][None, :]
    Ya = Y * sc["s"][None, :]
    K = a * Khat * sc["s"][None, :]
    Abar = a * Ahat
    Bz = np.hstack([T @ B - K @ D, K])
    Drho = np.hstack([-Ya @ D, Ya])
    checks = {"dims": dims, "staircase_blocks": blocks, "invariance_residual": inv_res,
              "output_residual": out_res}
    return NullspaceBasis(Abar, K, T, Ya, Cbar, Bz, Drho, _degrees(blocks, Y.shape[0]), a, ts, zeros * a,
                          checks)


# ---- the independent post-check ----------------------------------------------------------------------

def check_points(A, gen: SS, npoints: int = 6, seed: int = 0) -> np.ndarray:
    """Random complex test points at the time scale of plant and generator (discrete: near the unit circle),
    for the independent post-check :func:`decoupling_error`.

    Parameters
    ----------
    A : ndarray
        The plant's state matrix, n × n.
    gen : SS
        The generator [u; y] → r.
    npoints : int
        Number of points.
    seed : int
        Random seed.

    Returns
    -------
    ndarray
        Complex points, shape (npoints,).
    """
    rng = np.random.default_rng(seed)
    if gen.discrete:
        return np.exp(1j * rng.uniform(0.05, np.pi - 0.05, npoints)) * rng.uniform(0.8, 1.2, npoints)
    mags = np.abs(np.concatenate([np.linalg.eigvals(A) if A.size else [], gen.poles(), [1.0]]))
    scale = float(np.median(mags[mags > 0]))
    return scale * rng.uniform(0.1, 10, npoints) * np.exp(1j * rng.uniform(0.1, np.pi / 2, npoints))


def _resp(A, B, C, D, pts):
    out = np.empty((pts.size, C.shape[0], B.shape[1]), complex)
    out[:] = D
    if A.shape[0]:
        I = np.eye(A.shape[0])
        for i, p in enumerate(pts):
            out[i] += C @ np.linalg.solve(p * I - A, B)
    return out


def decoupling_error(gen: SS, A, B, C, D, Ech, Fch, with_u: bool, ku: int, points) -> float:
    """max over ``points`` of ‖Q(p)[G_·(p); δ]‖_F / (‖Q(p)‖_F ‖[G_·(p); δ]‖_F) for the channel (E_ch, F_ch).

    The generator composed with the plant, scaled by the sizes of both factors: 0 for an exact
    annihilator, O(1) for none (δ = I for the known input, 0 otherwise).

    Parameters
    ----------
    gen : SS
        The generator Q = [Q_u Q_y], r × (k_u + m).
    A : ndarray
        Plant state matrix, n × n.
    B : ndarray
        Plant known-input matrix, n × k_u (not used by the channel test itself).
    C : ndarray
        Plant output matrix, m × n.
    D : ndarray
        Plant known-input feedthrough, m × k_u (not used by the channel test itself).
    Ech : ndarray
        The channel's input matrix, n × k.
    Fch : ndarray
        The channel's feedthrough, m × k.
    with_u : bool
        The channel is the known input (δ = I).
    ku : int
        Number of known inputs k_u.
    points : ndarray
        Complex test points, shape (N,).

    Returns
    -------
    float
        The largest relative transfer.
    """
    if Ech.shape[1] == 0:
        return 0.0
    G = _resp(A, Ech, C, Fch, points)
    Q = gen.freqresp(points)
    worst = 0.0
    for i in range(points.size):
        low = np.zeros((ku, Ech.shape[1])) if not with_u else np.eye(ku)
        M = np.vstack([low, G[i]])  # generator input order [u; y]
        worst = max(worst, float(np.linalg.norm(Q[i] @ M) / max(np.linalg.norm(Q[i]) * np.linalg.norm(M),
                                                                1e-300)))
    return worst


# ---- step 2: stable realisation of the whole basis ------------------------------------------------------

def injection_gain(ns: NullspaceBasis, poles=None, weights=None) -> tuple[np.ndarray, str]:
    """The output injection L of the basis realisation (module docstring, step 2).

    eig(Ā − L C̄) = ``poles`` (:func:`~fdi_cli.numerics.placement.place_poles`) or, without poles, the filter-Riccati gain
    (always stabilising: (Ā, C̄) is observable) with ``weights`` (Q_b, R_b, S_b) — the Kalman weights of the basis
    state ε = T x − z, ε' = Ā ε + T w − K v, ρ = C̄ ε + Y_a v (Ding 2008, Sec. 7.2 with correlated noise; the design
    layer derives them from the plant's default filter weights, so that the residual does not depend on how the plant
    is written) — or, without weights, identity weights on the time-scaled pair.

    Parameters
    ----------
    ns : NullspaceBasis
        The basis (order n_r, q rows).
    poles : array_like, optional
        n_r poles in real time.
    weights : tuple, optional
        (Q_b n_r × n_r, R_b q × q, S_b n_r × q) in real time.

    Returns
    -------
    tuple
        (L : ndarray, n_r × q; how : str, "placed", "riccati" or "none").

    Raises
    ------
    PoleError
        If ``poles`` does not hold n_r poles.
    NumericsError
        If the Riccati solution does not verify.
    """
    nr, q = ns.order, ns.q
    if nr == 0:
        return np.zeros((0, q)), "none"
    a, discrete = ns.alpha, ns.ts is not None
    Ah = ns.Abar / a
    if poles is not None:
        import warnings

        from fdi_cli.numerics.placement import place_poles

        poles = np.asarray(poles, complex)
        if poles.size != nr:
            raise PoleError(f"the basis has order {nr}: give {nr} poles, got {poles.size}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            L = place_poles(Ah.T, ns.Cbar.T, poles / a).T
        return a * L, "placed"
    from fdi_cli.numerics.factorization import solve_filter_riccati

    # on the time-scaled basis (CT: the equation divided by α, Q/α, α R, S; the gain scales back with α, the DT
    # predictor gain does not); unit weights there without given ones
    Q, R, S = weights if weights is not None else (np.eye(nr), np.eye(q), None)
    if not discrete:
        Q, R = Q / a, R * a
    ric = solve_filter_riccati(Ah, ns.Cbar, (Q + Q.T) / 2, (R + R.T) / 2, S, discrete=discrete,
                               what="nullspace basis: stabilising injection (filter Riccati equation)")
    return (ric.L if discrete else a * ric.L), "riccati"


def stable_basis(ns: NullspaceBasis, poles=None, rows=None, weights=None) -> tuple[SS, np.ndarray, str]:
    """The basis with output injection, [u; y] → ρ (module docstring, step 2).

    Parameters
    ----------
    ns : NullspaceBasis
        The basis.
    poles : array_like, optional
        Poles of the injection (:func:`injection_gain`).
    rows : sequence of int, optional
        Rows of ρ to keep (default all).
    weights : tuple, optional
        The Riccati weights of :func:`injection_gain`.

    Returns
    -------
    tuple
        (system : SS, L : ndarray, how : str).

    Raises
    ------
    PoleError
        If ``poles`` does not hold n_r poles, or the injected basis is not stable.
    """
    L, how = injection_gain(ns, poles, weights)
    sysm = SS(ns.Abar - L @ ns.Cbar, ns.Bz + L @ ns.Drho, -ns.Cbar, ns.Drho, ns.ts)
    if rows is not None:
        sysm = sysm.rows(list(rows))
    if not is_stable(sysm.poles(), ns.ts is not None):
        raise PoleError("the injected basis is not stable")
    return sysm, L, how


def basis_fault_gains(ns: NullspaceBasis, L, Ef, Ff, points) -> np.ndarray:
    """‖ρ_L(λ) f-column‖ at ``points``, relative to ‖[E_f; F_f]‖ of that column (scaled state): the fault
    transfer of the stabilised basis.

    Parameters
    ----------
    ns : NullspaceBasis
        The basis.
    L : ndarray
        Its output injection, n_r × q.
    Ef : ndarray
        Fault input matrix, n × k_f.
    Ff : ndarray
        Fault feedthrough, m × k_f.
    points : array_like
        Complex points in real time, shape (N,).

    Returns
    -------
    ndarray
        Shape (k_f, N).
    """
    G, H = ns.fault_input(Ef, Ff)
    Acl = ns.Abar - L @ ns.Cbar
    R = _resp(Acl, G - L @ H, ns.Cbar, H, np.asarray(points, complex))
    return np.array([[np.linalg.norm(R[i][:, j]) for i in range(len(points))] for j in range(Ef.shape[1])])


__all__ = ["SENSITIVITY_FLOOR", "NullspaceBasis", "basis_fault_gains", "decoupling_error", "injection_gain",
           "nullspace_basis", "stable_basis", "check_points"]
