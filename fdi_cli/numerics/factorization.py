"""The filter Riccati equation and the co-inner–outer factorisation (CIOF) built on it.

One routine serves the unified solution (Ding 2008, Thms 7.16/7.18), the H2-optimal observer
(Thm 7.9), the analytic H∞/H− design (Thm 7.14, Alg. 7.8) and the CIOF of Lemmas 7.4/7.5 — with these corrections:

* CT (Lemma 7.4, (7.294)):  AY + YAᵀ + EEᵀ − (YCᵀ + EFᵀ)(FFᵀ)⁻¹(CY + FEᵀ) = 0,
  L = (YCᵀ + EFᵀ)(FFᵀ)⁻¹, V = (FFᵀ)^{−1/2};
* DT (Lemma 7.5, (7.299) in explicit form; corrected: L = (AXCᵀ + …), the book prints (AᵀXCᵀ + …)):  X = AXAᵀ + EEᵀ − (AXCᵀ + EFᵀ)(CXCᵀ + FFᵀ)⁻¹(CXAᵀ + FEᵀ),
  L = (AXCᵀ + EFᵀ)(CXCᵀ + FFᵀ)⁻¹, V = (CXCᵀ + FFᵀ)^{−1/2}.

Then V(F + C(pI − A + LC)⁻¹(E − LF)) is co-inner and M̂ = V(I − C(pI − A + LC)⁻¹L) is the inverse of
the co-outer factor: G = (A, E, C, F) = M̂⁻¹ N̂.

Every solution is verified: relative Riccati residual, symmetry/positive semidefiniteness and the
*stabilising* property (eigenvalues of A − LC stable by :func:`fdi_cli.numerics.stability.is_stable`). A failure raises :class:`~fdi_cli.errors.NumericsError` naming the failed condition.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import is_stable, stability_margin
from fdi_cli.numerics.statespace import SS


@dataclass(frozen=True)
class FilterRiccati:
    L: np.ndarray  # FDF (predictor) gain
    V: np.ndarray  # post-filter (H)^{-1/2}
    P: np.ndarray  # Y (CT) or X (DT)
    H: np.ndarray  # FFᵀ (CT) or CXCᵀ + FFᵀ (DT)
    residual: float  # relative Riccati residual
    closed_loop: np.ndarray  # eigenvalues of A − LC
    stability_margin: float  # CT: −max Re λ / scale; DT: 1 − max |λ|
    discrete: bool

    def checks(self, prefix: str = "riccati") -> dict:
        return {f"{prefix}_relative_residual": self.residual,
                f"{prefix}_stability_margin": self.stability_margin,
                f"{prefix}_closed_loop_poles": [complex(z) for z in np.round(self.closed_loop, 10)]}


def inv_sqrt_psd(H: np.ndarray, what: str = "matrix") -> np.ndarray:
    """A normalising factor V with V H Vᵀ = I of a positive definite H, e.g. the post-filter
    V = (F Fᵀ)^{−1/2} of Ding 2008, Lemma 7.4.

    The definiteness test and the factor are computed on the unit-diagonal scaling H_n = D^{−½} H D^{−½}
    (D = diag H), so that outputs in other units (y → S y, S diagonal) do not make H look singular:
    W = H_n^{−½} D^{−½} has W H Wᵀ = I to rounding. V is the symmetric H^{−½} the book writes, the symmetric
    polar factor of W (W = U P, V = P), whenever it keeps V H V = I to ``equation_rtol``; for H so badly scaled
    that it does not (its error grows with cond W), V = W, the same post-filter up to a rotation of the residual.

    Parameters
    ----------
    H : ndarray
        Symmetric, shape (m, m).
    what : str
        The matrix, named in the error message.

    Returns
    -------
    ndarray
        Shape (m, m), V H Vᵀ = I.

    Raises
    ------
    NumericsError
        If H is not positive definite (λ_min(H_n) ≤ 1e-13).
    """
    H = (H + H.T) / 2
    d = np.diag(H)
    if d.size and np.any(d <= 0):
        raise NumericsError(f"{what} is not positive definite (diagonal entry {d.min():.2e})")
    s = 1.0 / np.sqrt(d)
    w, U = np.linalg.eigh(s[:, None] * H * s[None, :])
    if w.size and w[0] <= 1e-13 * max(w[-1], np.finfo(float).tiny):
        raise NumericsError(f"{what} is not positive definite (λ_min/λ_max = {w[0] / max(w[-1], 1e-300):.2e} "
                            "with unit diagonal)")
    W = ((U / np.sqrt(w)[None, :]) @ U.T) * s[None, :]
    _, sv, Yt = np.linalg.svd(W)
    V = (Yt.T * sv[None, :]) @ Yt
    V = (V + V.T) / 2
    if np.linalg.norm(V @ H @ V - np.eye(len(H)), 2) <= defaults["equation_rtol"]:
        return V
    return W


def _normalised_lambda_min(H: np.ndarray) -> float:
    """λ_min of the symmetric part of H scaled to unit diagonal, D^{−½} H D^{−½} (0 when a diagonal entry is
    not positive): a definiteness test independent of the units of the outputs (y → S y, S diagonal)."""
    H = (H + H.T) / 2
    d = np.diag(H)
    if np.any(d <= 0):
        return 0.0
    s = 1.0 / np.sqrt(d)
    return float(np.linalg.eigvalsh(s[:, None] * H * s[None, :])[0])


def _maximal_care(A, B, Q, R, S, what: str) -> np.ndarray:
    """The solution of AᵀP + PA − (PB + S)R⁻¹(BᵀP + Sᵀ) + Q = 0 from the n eigenvalues of the Hamiltonian
    with the smallest real parts (ordered real Schur form): the maximal solution when some eigenvalues lie on
    the imaginary axis, where scipy's solver (≥ 1.15) refuses. Verified by the caller like any solution."""
    from scipy.linalg import schur

    n = A.shape[0]
    Ri = np.linalg.inv(R)
    Ah = A - B @ Ri @ S.T
    H = np.block([[Ah, -B @ Ri @ B.T], [-(Q - S @ Ri @ S.T), -Ah.T]])
    cut = np.sort(np.linalg.eigvals(H).real)[n - 1]
    T, Z, sdim = schur(H, output="real", sort=lambda re, im: re <= cut)
    if sdim != n:
        raise NumericsError(f"{what}: no maximal solution (the Hamiltonian's spectrum does not split {n} + {n})")
    U1, U2 = Z[:n, :n], Z[n:, :n]
    if np.linalg.cond(U1) > 1e12:
        raise NumericsError(f"{what}: no maximal solution (the stable invariant subspace is not a graph)")
    return np.linalg.solve(U1.T, U2.T).T


def filter_riccati(A, C, E, F, discrete: bool, what: str = "filter Riccati equation",
                   require_stabilising: bool = True) -> FilterRiccati:
    """Stabilising solution of the filter Riccati equation with cross term of the model (A, E, C, F)
    (Ding 2008, Lemma 7.4 (7.294) CT / Lemma 7.5 (7.299) DT, corrected as in the module docstring):
    :func:`solve_filter_riccati` with Q = E Eᵀ, R = F Fᵀ, S = E Fᵀ.

    Parameters
    ----------
    A : array_like
        State matrix, n × n.
    C : array_like
        Output matrix, m × n.
    E : array_like
        Input matrix of the model, n × k.
    F : array_like
        Feedthrough of the model, m × k (CT: full row rank).
    discrete : bool
        Discrete-time (DTARS) or continuous-time equation.
    what : str
        The equation, named in error messages.
    require_stabilising : bool
        False returns a maximal, non-stabilising solution (e.g. Ding's Ex. 7.4, where Thm 7.9's A3
        fails) instead of raising; the margin is then reported, not enforced.

    Returns
    -------
    FilterRiccati
        Gain L (n × m), post-filter V (m × m), solution P (n × n), H, residual, closed-loop
        eigenvalues of A − LC and their stability margin.

    Raises
    ------
    NumericsError
        If there is no (stabilising) solution or it does not verify (the failed condition is named).
    """
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    C = np.asarray(C, float).reshape(-1, n)
    E = np.asarray(E, float).reshape(n, -1)
    F = np.asarray(F, float).reshape(C.shape[0], -1)
    return solve_filter_riccati(A, C, E @ E.T, F @ F.T, E @ F.T, discrete, what, require_stabilising)


def solve_filter_riccati(A, C, Q, R, S=None, discrete: bool = False, what: str = "filter Riccati equation",
                         require_stabilising: bool = True) -> FilterRiccati:
    """The one Riccati solver of fdi: the stabilising solution P of the filter Riccati equation with weights
    Q = Qᵀ ⪰ 0 (state), R = Rᵀ ≻ 0 (measurement) and cross term S (Ding 2008, Lemmas 7.4/7.5).

    * CT: AP + PAᵀ + Q − (PCᵀ + S)R⁻¹(CP + Sᵀ) = 0, gain L = (PCᵀ + S)R⁻¹, H = R;
    * DT: P = APAᵀ + Q − (APCᵀ + S)H⁻¹(CPAᵀ + Sᵀ), H = CPCᵀ + R, predictor gain L = (APCᵀ + S)H⁻¹.

    Verified: relative residual, P ⪰ 0, A − LC stable. scipy mapping: CT ``solve_continuous_are(Aᵀ, Cᵀ,
    Q, R, s=S)``, DT ``solve_discrete_are(Aᵀ, Cᵀ, Q, R, s=S)``, on the balanced state (diagonal similarity
    by powers of 2) and mapped back. The control Riccati equation of (A, B) is this equation for (Aᵀ, Bᵀ).

    Parameters
    ----------
    A : array_like
        State matrix, n × n.
    C : array_like
        Output matrix, m × n.
    Q : array_like
        State weight, n × n.
    R : array_like
        Measurement weight, m × m (CT: positive definite).
    S : array_like, optional
        Cross term, n × m (zero if omitted).
    discrete : bool
        Discrete-time or continuous-time equation.
    what : str
        The equation, named in error messages.
    require_stabilising : bool
        False (continuous time only) accepts a maximal, non-stabilising solution.

    Returns
    -------
    FilterRiccati
        L (n × m), V = H^{−1/2} (m × m), P (n × n), H, residual, eigenvalues of A − LC, margin.

    Raises
    ------
    NumericsError
        R singular (CT), C P Cᵀ + R singular (DT), no stabilising solution, residual above ``riccati_rtol``, P not positive
        semidefinite, or A − LC not stable.
    """
    from scipy.linalg import solve_continuous_are, solve_discrete_are

    from fdi_cli.numerics.balancing import balance

    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    C = np.asarray(C, float).reshape(-1, n)
    m = C.shape[0]
    Q = np.asarray(Q, float).reshape(n, n)
    R = np.asarray(R, float).reshape(m, m)
    S = np.zeros((n, m)) if S is None else np.asarray(S, float).reshape(n, m)
    Ab, _, Cb, t = balance(A, None, C)
    Q, S = Q / np.outer(t, t), S / t[:, None]
    if not discrete:
        if m and _normalised_lambda_min(R) <= 1e-12:
            raise NumericsError(f"{what}: the measurement weight R = F Fᵀ is singular (F lacks full row rank: zeros "
                                "at infinity); the continuous-time filter Riccati equation needs R ≻ 0")
    try:
        if discrete:
            P = solve_discrete_are(Ab.T, Cb.T, Q, R, s=S)
        else:
            P = solve_continuous_are(Ab.T, Cb.T, Q, R, s=S)
    except (np.linalg.LinAlgError, ValueError) as exc:
        if require_stabilising or discrete:
            raise NumericsError(f"{what}: no stabilising solution ({exc}); the rank condition "
                                "rank [A − pI, E; C, F] = n + m on the stability boundary probably fails") from None
        P = _maximal_care(Ab.T, Cb.T, Q, R, S, what)
    P = (P + P.T) / 2
    if discrete:
        H = Cb @ P @ Cb.T + R
        lam = _normalised_lambda_min(H) if m else 1.0
        if lam <= defaults["rank_rtol"]:
            raise NumericsError(f"{what}: the innovation covariance C P Cᵀ + R is singular (λ_min = {lam:.2e} with "
                                "unit diagonal): some output combination is neither noisy nor driven by the inputs of "
                                "the equation, so no filter gain exists")
        K = (Ab @ P @ Cb.T + S) @ np.linalg.inv(H)
        res = Ab @ P @ Ab.T - P + Q - (Ab @ P @ Cb.T + S) @ np.linalg.solve(H, Cb @ P @ Ab.T + S.T)
        scale = np.linalg.norm(Ab @ P @ Ab.T) + np.linalg.norm(P) + np.linalg.norm(Q)
    else:
        H = R
        K = (P @ Cb.T + S) @ np.linalg.inv(R)
        res = Ab @ P + P @ Ab.T + Q - (P @ Cb.T + S) @ np.linalg.solve(R, Cb @ P + S.T)
        scale = 2 * np.linalg.norm(Ab @ P) + np.linalg.norm(Q) + np.linalg.norm(K @ R @ K.T)
    if not np.all(np.isfinite(P)):
        raise NumericsError(f"{what}: non-finite solution")
    rel = float(np.linalg.norm(res) / max(scale, np.finfo(float).tiny))
    if rel > defaults["riccati_rtol"]:
        raise NumericsError(f"{what}: the solution does not verify (relative residual {rel:.2e} > "
                            f"{defaults['riccati_rtol']:g})")
    ev = np.linalg.eigvalsh(P) if n else np.zeros(0)
    psd_scale = max(abs(ev[-1]) if ev.size else 0.0, float(np.linalg.norm(Q)) / max(float(np.linalg.norm(Ab)), 1e-300))
    if ev.size and ev[0] < -defaults["psd_rtol"] * max(psd_scale, 1e-300):
        raise NumericsError(f"{what}: solution not positive semidefinite (λ_min = {ev[0]:.3e})")
    L = t[:, None] * K  # back to the original coordinates (Ab = T⁻¹AT, so L = T K̂)
    Pm = (t[:, None] * P) * t[None, :]
    cl = np.linalg.eigvals(A - L @ C) if n else np.zeros(0, complex)
    margin = stability_margin(cl, discrete)
    if require_stabilising and not is_stable(cl, discrete):
        raise NumericsError(f"{what}: the solution is not stabilising (A − LC has eigenvalues "
                            f"{np.array2string(cl[np.argsort(-cl.real)][:3], precision=4)}, relative margin "
                            f"{margin:.2e}); the rank condition on the stability boundary fails")
    V = inv_sqrt_psd(H, f"{what}: {'C X Cᵀ + F Fᵀ' if discrete else 'F Fᵀ'}")
    return FilterRiccati(L=L, V=V, P=Pm, H=H, residual=rel, closed_loop=cl, stability_margin=margin,
                         discrete=discrete)


def ciof(sys: SS, what: str = "co-inner–outer factorisation") -> tuple[SS, SS, FilterRiccati]:
    """Co-inner–outer factorisation of a surjective G = (A, B, C, D) (Ding 2008, Lemma 7.4 CT / Lemma 7.5 DT).

    G = M̂⁻¹ N̂ with N̂ co-inner and M̂ = V(I − C(pI − A + LC)⁻¹L) ∈ RH∞ the inverse of the co-outer factor
    (when G is stable). Conditions: (C, A) detectable and rank [A − pI, B; C, D] = n + m on the stability
    boundary (incl. ∞ in CT).

    Parameters
    ----------
    sys : SS
        G, m × k with rank m on the boundary, order n.
    what : str
        The factorisation, named in error messages.

    Returns
    -------
    tuple
        (M̂ : SS, m × m; N̂ : SS, m × k; the :class:`FilterRiccati` solution).

    Raises
    ------
    NumericsError
        As :func:`filter_riccati`.
    """
    r = filter_riccati(sys.A, sys.C, sys.B, sys.D, sys.discrete, what)
    Ao = sys.A - r.L @ sys.C
    Mh = SS(Ao, r.L, -r.V @ sys.C, r.V, sys.ts)
    Nh = SS(Ao, sys.B - r.L @ sys.D, r.V @ sys.C, r.V @ sys.D, sys.ts)
    return Mh, Nh, r


def coinner_error(sys: SS, omega=None) -> float:
    """max over a frequency grid of ‖G(jω)G*(jω) − I‖₂ (0 for a co-inner G, Ding 2008, Def. 7.2).

    Parameters
    ----------
    sys : SS
        G, m × k.
    omega : array_like, optional
        Frequencies [rad/s]; default 200 log-spaced points and ω = 0 (40 for n > 60: each point costs
        a dense n × n solve).

    Returns
    -------
    float
        The largest deviation from co-inner.
    """
    from fdi_cli.numerics.norms import frequency_grid

    if omega is None:
        omega = np.concatenate([[0.0], frequency_grid(sys, 200 if sys.n <= 60 else 40)])
    G = sys.at_frequencies(np.asarray(omega, float))
    I = np.eye(sys.n_outputs)
    return float(max(np.linalg.norm(g @ g.conj().T - I, 2) for g in G))


__all__ = ["FilterRiccati", "ciof", "coinner_error", "filter_riccati", "inv_sqrt_psd", "solve_filter_riccati"]
