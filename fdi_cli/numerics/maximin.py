"""The maximin combination of a linear space of residuals: the one whose smallest fault gain is largest.

Every vector of an exactly decoupled residual space is decoupled; Ding 2008 leaves the choice free
(Secs. 5.6, 6.6) and the fault sensitivity decides it. With the gain of fault i written as a quadratic
form wᵀM_i w in the combination weights w and the size of the residual as wᵀG w, the criterion is

    max over w of  min_i  wᵀM_i w / wᵀG w.

Its dual, min over the simplex of λ_max(Σ λ_i M_i, G), is convex; it is minimised by multiplicative
weights (the subgradient in λ_i is the gain wᵀM_i w of the top generalised eigenvector). The best primal
vector met on the way is refined locally (SLSQP on max t s.t. wᵀM_i w ≥ t, wᵀG w = 1) and returned with
the dual value, an upper bound on the optimum, so the remaining gap is visible (for two faults the bound
is the optimum: the joint numerical range of two quadratic forms is convex).
"""

from __future__ import annotations

import numpy as np


def maximin_quadratic(Ms, G, iterations: int = 200) -> dict | None:
    """The combination w maximising min_i wᵀM_i w / wᵀG w (module docstring).

    Parameters
    ----------
    Ms : sequence of ndarray
        Real symmetric positive semidefinite d × d matrices, one per fault (gain² = wᵀM_i w).
    G : ndarray
        Real symmetric positive definite d × d matrix (size² of the residual = wᵀG w).
    iterations : int
        Multiplicative-weights steps on the dual.

    Returns
    -------
    dict or None
        ``w`` (unit 2-norm weights), ``min_gain`` (√ of the smallest ratio reached), ``dual_bound``
        (√ of the dual value: no combination does better); None without faults or for d < 2.
    """
    from scipy.linalg import eigh

    Ms = [np.asarray(M, float) for M in Ms]
    G = np.asarray(G, float)
    if not Ms or G.shape[0] < 2:
        return None
    lam = np.full(len(Ms), 1.0 / len(Ms))
    best, dual = None, np.inf
    for _ in range(iterations):
        vals, vecs = eigh(sum(li * M for li, M in zip(lam, Ms)), G)
        dual = min(dual, float(vals[-1]))
        w = vecs[:, -1]
        g = np.array([float(w @ M @ w) for M in Ms]) / float(w @ G @ w)
        if best is None or g.min() > best[0]:
            best = (float(g.min()), w / np.linalg.norm(w))
        lam = lam * np.exp(-4.0 * (g - g.min()) / max(float(g.max()), 1e-300))
        lam = lam / lam.sum()
    best = _polish(Ms, G, best)
    return {"w": best[1], "min_gain": float(np.sqrt(max(best[0], 0.0))), "dual_bound": float(np.sqrt(max(dual, 0.0)))}


def _polish(Ms, G, best):
    """Local refinement of max t s.t. wᵀM_i w ≥ t, wᵀG w = 1 from the best eigenvector (SLSQP): the optimum may
    combine several top eigenvectors, which the dual iteration alone does not reach. Kept only if better."""
    from scipy.optimize import minimize

    w0 = best[1] / np.sqrt(float(best[1] @ G @ best[1]))
    cons = [{"type": "ineq", "fun": (lambda x, M=M: float(x[:-1] @ M @ x[:-1]) - x[-1]),
             "jac": (lambda x, M=M: np.append(2 * M @ x[:-1], -1.0))} for M in Ms]
    cons.append({"type": "eq", "fun": lambda x: float(x[:-1] @ G @ x[:-1]) - 1.0,
                 "jac": lambda x: np.append(2 * G @ x[:-1], 0.0)})
    res = minimize(lambda x: -x[-1], np.append(w0, best[0]), jac=lambda x: np.append(np.zeros(x.size - 1), -1.0),
                   constraints=cons, method="SLSQP", options={"maxiter": 200, "ftol": 1e-12})
    w = res.x[:-1]
    g = min(float(w @ M @ w) for M in Ms) / max(float(w @ G @ w), 1e-300)
    return (g, w / np.linalg.norm(w)) if np.all(np.isfinite(w)) and g > best[0] else best


def gain_forms(responses) -> list[np.ndarray]:
    """Quadratic forms M_i = Re(Σ_p g_i(p) g_i(p)ᴴ) of complex gains linear in real weights.

    Parameters
    ----------
    responses : sequence of ndarray
        Per fault, a d × N complex array: the fault's response at N points for each of the d basis
        residuals (the gain of the combination w is ‖wᵀ g_i‖).

    Returns
    -------
    list of ndarray
        Real symmetric d × d matrices with wᵀM_i w = ‖wᵀ g_i‖².
    """
    return [np.real(g @ g.conj().T) for g in responses]


def maximin_combination(g, Q, gain: str) -> tuple[np.ndarray, dict]:
    """The combination h of d candidate residuals (all decoupled) maximising the smallest fault gain
    ‖hᵀ g_j‖ relative to the generator size (Σ_p ‖hᵀ Q(p)‖²_F)^1/2 (:func:`maximin_quadratic`).

    Parameters
    ----------
    g : ndarray
        Fault responses, shape (d, k_f, N): residual i, fault j, point.
    Q : ndarray
        Generator responses [u; y] → r_i at the probe points, shape (d, N_p, k_u + m).
    gain : str
        What g measures (for the record).

    Returns
    -------
    tuple
        (h : ndarray, unit weights; info : dict with ``min_gain``, ``unoptimised_min_gain`` (equal weights),
        ``dual_bound`` (no combination does better) and ``criterion``).
    """
    dim = Q.shape[0]
    Ms = gain_forms([g[:, j, :] for j in range(g.shape[1])])
    Qf = Q.reshape(dim, -1)
    G = np.real(Qf @ Qf.conj().T)
    G = G + 1e-14 * max(float(np.trace(G)), 1e-300) * np.eye(dim)  # positive definite for eigh

    def crit(h):
        return float(np.sqrt(min(float(h @ M @ h) for M in Ms) / max(float(h @ G @ h), 1e-300)))

    h0 = np.ones(dim) / np.sqrt(dim)
    info = {"unoptimised_min_gain": crit(h0),
            "criterion": f"max over combinations of the smallest fault gain {gain} / (Σ_p ‖Q(p)‖²_F)^1/2 at the "
                         "probe points (fault columns of unit norm)"}
    res = maximin_quadratic(Ms, G) if dim > 1 else None
    h = res["w"] if res is not None and crit(res["w"]) > info["unoptimised_min_gain"] else h0
    info.update({"min_gain": crit(h), "dual_bound": res["dual_bound"] if res else info["unoptimised_min_gain"]})
    return h, info


__all__ = ["gain_forms", "maximin_combination", "maximin_quadratic"]
