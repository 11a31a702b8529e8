"""Observer realisations of parity relations (Ding 2008, Thm 5.7 / Alg. 5.1 and Thm 5.12).

Given a parity vector v_s = [v_{s,0} … v_{s,s}] (v_s H_{o,s} = 0) and the last column g of the
companion matrix G = [G_o g], the diagnostic observer

    z' = G z + H u + L y,      r = v y − w z − q u

with T (rows t_i = Σ_{j=i}^{s} v_{s,j} C A^{j−i}), L (row i = −v_{s,i−1} − g_i v_{s,s}),
H = T B − L D, w = [0 … 0 1], v = v_{s,s}, q = v_{s,s} D solves the Luenberger equations
T A − G T = L C, v C − w T = 0. With g = 0 it is the s-step dead-beat observer whose residual equals
the parity residual v_s (y_s − H_{u,s} u_s) exactly (Ding 2008, eq. 5.104–5.105, Ch. 5 digest §5.L).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DiagnosticObserver:
    G: np.ndarray
    H: np.ndarray
    L: np.ndarray
    T: np.ndarray
    v: np.ndarray  # 1 x m
    w: np.ndarray  # 1 x s
    q: np.ndarray  # 1 x k_u


def companion_last_column(poles: np.ndarray) -> np.ndarray:
    """g with det(pI − [G_o g]) = Π (p − λ_i): g_i = −c_{i−1} (Ch. 5 digest §0)."""
    c = np.real_if_close(np.poly(poles))  # [1, c_{s-1}, ..., c_0]
    c = np.real(c)
    return -c[::-1][:-1].astype(float)


def companion(g: np.ndarray) -> np.ndarray:
    s = g.size
    G = np.zeros((s, s))
    if s > 1:
        G[1:, :-1] = np.eye(s - 1)
    G[:, -1] = g
    return G


def do_from_parity_vector(A, B, C, D, v_s: np.ndarray, g: np.ndarray) -> DiagnosticObserver:
    """Theorem 5.7 / 5.12: the diagnostic observer of order s for the parity vector ``v_s``."""
    m = C.shape[0]
    s = v_s.size // m - 1
    if s < 1:
        raise ValueError("a parity vector of order s >= 1 is needed")
    blocks = v_s.reshape(s + 1, m)  # blocks[i] = v_{s,i}
    n = A.shape[0]
    CA = [C]
    for _ in range(s - 1):
        CA.append(CA[-1] @ A)
    T = np.zeros((s, n))
    for i in range(1, s + 1):
        for j in range(i, s + 1):
            T[i - 1] += blocks[j] @ CA[j - i]
    L = -(blocks[:s] + np.outer(g, blocks[s]))
    H = T @ B - L @ D
    w = np.zeros((1, s))
    w[0, -1] = 1.0
    v = blocks[s][None, :]
    return DiagnosticObserver(G=companion(g), H=H, L=L, T=T, v=v, w=w, q=v @ D)


def luenberger_residuals(A, C, obs: DiagnosticObserver) -> dict[str, float]:
    """Relative residuals ‖TA − GT − LC‖ and ‖vC − wT‖ (verification, Ch. 5 digest §5.G)."""
    scale = max(np.linalg.norm(obs.T @ A), np.linalg.norm(obs.L @ C), np.linalg.norm(obs.T), 1e-300)
    r1 = np.linalg.norm(obs.T @ A - obs.G @ obs.T - obs.L @ C) / scale
    scale2 = max(np.linalg.norm(obs.v @ C), np.linalg.norm(obs.T), 1e-300)
    r2 = np.linalg.norm(obs.v @ C - obs.w @ obs.T) / scale2
    return {"luenberger_TA_GT_LC": float(r1), "output_vC_wT": float(r2)}
