"""GLR tests with bounded faults or disturbances (Ding 2008, Secs. 10.4, 11.1; Algs 10.6–10.12, 11.1–11.3).

* :func:`kalman_gain` — the book's gain (7.70) L = Y Cᵀ(CYCᵀ+Σν)⁻¹ with Σ_r = Σν + CYCᵀ (convention
  ``book``) or the standard predictor gain K = A X Cᵀ(CXCᵀ+Σν)⁻¹ with Σ_r = Σν + CXCᵀ (``consistent``).
* :func:`kf_glr_threshold` — Alg 10.6 (threshold, eq. 10.47), Alg 10.7 (FAR bound of Γ > L̄_f²),
  Alg 10.8 (online Γ). ``convention="book"`` reproduces Ex. 10.1 (dof = s, book gain);
  ``"consistent"`` (default) uses the true innovation, dof = m(s+1), whitened statistic rᵀΣ̃⁻¹r, for
  which FAR ≤ α is guaranteed (the book's design misses its FAR).
* :func:`parity_glr_threshold` — Algs 10.11/10.12 (exact window covariance, no e(k−s) ≈ 0).
* :func:`bounded_disturbance_threshold` — Algs 11.1 (FAR of rᵀΣ̃⁻¹r > δ²_rd/λ_min), 11.3 (eq. 11.18) with
  Σ̃ from (11.15) or block diagonal; reproduces Ex. 11.1 (68.0159 three sensors, 26.335 one sensor).
"""

from __future__ import annotations

import numpy as np


def kalman_gain(Ad, C, Q, R, convention: str = "consistent") -> dict:
    from fdi_cli.numerics.factorization import solve_filter_riccati

    X = solve_filter_riccati(Ad, C, Q, R, None, True, "the Kalman filter Riccati equation (7.73)").P
    S = C @ X @ C.T + R
    if convention == "book":
        Y = X - X @ C.T @ np.linalg.solve(S, C @ X)
        L = Y @ C.T @ np.linalg.inv(C @ Y @ C.T + R)
        Sr = R + C @ Y @ C.T
    else:
        L = Ad @ X @ C.T @ np.linalg.inv(S)
        Sr = S
    return {"L": L, "X": X, "Sigma_r": (Sr + Sr.T) / 2}


def toeplitz_fault(Ab, Eb, C, F, s) -> np.ndarray:
    """M_{f,s}: lower block Toeplitz, diagonal F, block (i, j<i) C Ā^{i−j−1} Ē (Sec. 10.4.1)."""
    m, k = F.shape
    H = [F] + [C @ np.linalg.matrix_power(Ab, i) @ Eb for i in range(s)]
    M = np.zeros(((s + 1) * m, (s + 1) * k))
    for i in range(s + 1):
        for j in range(i + 1):
            M[i * m:(i + 1) * m, j * k:(j + 1) * k] = H[i - j]
    return M


def _inv_sqrt(S):
    w, U = np.linalg.eigh((S + S.T) / 2)
    return U @ np.diag(w ** -0.5) @ U.T


def kf_glr_threshold(Ad, C, Q, R, Ef, Ff, Lf: float, s: int, alpha: float, convention: str = "consistent",
                     dof: str | None = None) -> dict:
    """Algs 10.6–10.7 for a Kalman residual with ‖f‖_s ≤ L_f under H0 (eqs. 10.34–10.47).

    δ̄² = (s+1) L_f² λ_max(Σ̃^{-1/2} M Mᵀ Σ̃^{-1/2}), J_th = ncx2.isf(α, dof, δ̄²) for the whitened window
    statistic; dof = s (book, Ex. 10.1) or m(s+1) (consistent). Also γ = λ_min and the Alg 10.7 FAR bound.
    """
    from scipy.stats import chi2, ncx2

    kg = kalman_gain(Ad, C, Q, R, convention)
    L, Sr = kg["L"], kg["Sigma_r"]
    m = C.shape[0]
    Ab = Ad - L @ C
    Eb = Ef - L @ Ff
    M = toeplitz_fault(Ab, Eb, C, Ff, s)
    Sih = np.kron(np.eye(s + 1), _inv_sqrt(Sr))
    lam = np.linalg.eigvalsh(Sih @ M @ M.T @ Sih)
    Lbar2 = (s + 1) * Lf ** 2
    d2 = Lbar2 * float(lam.max())
    df = {"book": s, "consistent": m * (s + 1)}[dof or convention]
    thr = float(ncx2.isf(alpha, df, d2)) if d2 > 0 else float(chi2.isf(alpha, df))
    gam = float(lam.min())
    far_bound = float(ncx2.sf(gam * Lbar2, df, d2)) if d2 > 0 else float(chi2.sf(gam * Lbar2, df))
    return {"value": thr, "L": L, "Sigma_r": Sr, "delta2": d2, "lambda_max": float(lam.max()), "gamma": gam,
            "dof": df, "far_bound_alg_10_7": far_bound, "M": M, "Abar": Ab,
            "statistic": "Γ = rᵀ(MMᵀ)⁻¹r (book, Alg 10.8)" if convention == "book" else "rᵀ Σ̃_r⁻¹ r (whitened)",
            "convention": convention}


def glr_gamma_statistic(r_window: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Alg 10.8: Γ = rᵀ (M Mᵀ)⁻¹ r for stacked windows r (..., dim), Cholesky solve."""
    from scipy.linalg import cho_factor, cho_solve

    c = cho_factor(M @ M.T)
    x = cho_solve(c, np.moveaxis(r_window, -1, 0).reshape(M.shape[0], -1))
    return (np.moveaxis(r_window, -1, 0).reshape(M.shape[0], -1) * x).sum(axis=0).reshape(r_window.shape[:-1])


def parity_glr_threshold(A, B, C, D, Ef, Ff, Sigma_eta, Sigma_nu, V, s: int, Lf: float, alpha: float) -> dict:
    """Algs 10.11/10.12: parity residual r = V(y_s − H_u u_s) = V H_f f_s + V(ν_s + H_η η_s).

    Σ = V(I⊗Σν + H_η(I⊗Ση)H_ηᵀ)Vᵀ (exact within the window), δ̄² = (s+1)L_f² λ_max(Σ^{-1/2} M Mᵀ Σ^{-1/2}),
    J_th = ncx2.isf(α, rows(V), δ̄²) on rᵀΣ⁻¹r; FAR bound of Γ > L̄_f² (Alg 10.12)."""
    from scipy.stats import ncx2

    n, m = A.shape[0], C.shape[0]
    Hf = toeplitz_fault(A, Ef, C, Ff, s)
    He = toeplitz_fault(A, np.eye(n), C, np.zeros((m, n)), s)
    Sig = V @ (np.kron(np.eye(s + 1), Sigma_nu) + He @ np.kron(np.eye(s + 1), Sigma_eta) @ He.T) @ V.T
    M = V @ Hf
    Sih = _inv_sqrt(Sig)
    lam = np.linalg.eigvalsh(Sih @ M @ M.T @ Sih)
    Lbar2 = (s + 1) * Lf ** 2
    d2 = Lbar2 * float(lam.max())
    df = V.shape[0]
    return {"value": float(ncx2.isf(alpha, df, d2)), "delta2": d2, "dof": df, "Sigma": Sig, "M": M,
            "far_bound_alg_10_12": float(ncx2.sf(float(lam.min()) * Lbar2, df, d2))}


def sigma_tilde(Ab, C, V, L, Q, S, R, s, initial_P=None) -> np.ndarray:
    """Σ̃ of (11.15): the stacked fault-free residual covariance from (η, ν) over the window; with
    ``initial_P`` the initial-error term A_s P A_sᵀ is added (the book's Ex. 11.1 omits it)."""
    n, m = Ab.shape[0], C.shape[0]
    mr = V.shape[0]
    P = np.zeros(((s + 1) * mr, (s + 1) * (n + m)))
    for i in range(s + 1):
        P[i * mr:(i + 1) * mr, i * (n + m) + n:(i + 1) * (n + m)] = V
        for j in range(i):
            blk = V @ C @ np.linalg.matrix_power(Ab, i - 1 - j)
            P[i * mr:(i + 1) * mr, j * (n + m):j * (n + m) + n] = blk
            P[i * mr:(i + 1) * mr, j * (n + m) + n:(j + 1) * (n + m)] = -blk @ L
    St = P @ np.kron(np.eye(s + 1), np.block([[Q, S], [S.T, R]])) @ P.T
    if initial_P is not None:
        As = np.vstack([V @ C @ np.linalg.matrix_power(Ab, i) for i in range(s + 1)])
        St = St + As @ initial_P @ As.T
    return (St + St.T) / 2


def hinf_dt(Ab, B, C, D, n: int = 20001) -> float:
    """Discrete H∞ norm by a dense sweep on [0, π] (used for δ_rd, eq. 11.7; cross-checked by norms.hinf_norm)."""
    z = np.exp(1j * np.linspace(0, np.pi, n))
    G = C[None] @ np.linalg.solve(z[:, None, None] * np.eye(Ab.shape[0])[None] - Ab[None],
                                  np.broadcast_to(B, (n, *B.shape))) + D[None]
    return float(np.linalg.svd(G, compute_uv=False)[:, 0].max())


def bounded_disturbance_threshold(Ab, L, C, V, Fd, Ed, Q, S, R, s, delta_d, alpha, energy: str = "per_sample",
                                  sigma: str = "11.15", Sigma_r=None) -> dict:
    """Algs 11.1 and 11.3 (Sec. 11.1): statistic rᵀΣ̃⁻¹r over s+1 samples with ‖r_d‖ ≤ δ_rd.

    δ_rd = ‖V(C(zI−Ā)⁻¹Ē_d + F_d)‖∞ · δ (eq. 11.7), δ² = window energy of d: δ_d² (``energy="window"``) or
    m_d(s+1)δ_d² (``"per_sample"``, each channel ≤ δ_d at every sample, Ex. 11.1(b)). Σ̃ from (11.15)
    (``sigma="11.15"``) or I⊗Σ_r (``"blockdiag"``, Ex. 11.1(a)). nc = δ²_rd/λ_min(Σ̃),
    J_th = ncx2.isf(α, m_r(s+1), nc) (11.18); Alg 11.1: FAR ≤ 1 − ncx2.cdf(nc, dof, nc) for J_th = nc.
    """
    from scipy.stats import ncx2

    Eb = Ed - L @ Fd
    g = hinf_dt(Ab, Eb, V @ C, V @ Fd)
    mr = V.shape[0]
    e2 = delta_d ** 2 * (Fd.shape[1] * (s + 1) if energy == "per_sample" else 1.0)
    drd2 = g ** 2 * e2
    if sigma == "blockdiag":
        lmin = float(np.linalg.eigvalsh(V @ Sigma_r @ V.T).min())
    else:
        lmin = float(np.linalg.eigvalsh(sigma_tilde(Ab, C, V, L, Q, S, R, s)).min())
    nc = drd2 / lmin
    dof = mr * (s + 1)
    return {"value": float(ncx2.isf(alpha, dof, nc)), "hinf": g, "delta_rd2": drd2, "lambda_min": lmin,
            "noncentrality": nc, "dof": dof, "far_alg_11_1": float(ncx2.sf(nc, dof, nc))}
