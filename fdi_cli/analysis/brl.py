"""Bounded-real-lemma block matrices for the LMIs of Ch. 7–8 (Ding 2008, Sec. 7.2, Lemma 7.8 CT and Lemma 7.9 DT;
Sec. 8.1, Lemma 8.1).

* :func:`brl_blocks` — the bounded real lemma built from the products ``P A``, ``P B`` (so that structured P
  and the observer change of variables ``Y = P L`` can be used by the designs).
* :func:`extended_brl_blocks` — the dilated BRL with a slack G decoupled from P (parameter-dependent
  Lyapunov matrices over a polytope).
* :func:`robustify` — Lemma 8.1's bounding step
  ``M0 + Lm Δ Nm + (·)ᵀ < 0  ⇐  [[M0 + ε Nmᵀ Nm, Lm], [Lmᵀ, −ε I]] < 0`` for ΔᵀΔ ≤ I
  (the standard use of Lemma 8.1).
* :func:`bmat`, :func:`symm`, :func:`neg_def`, :func:`Z`, :func:`I` — library-agnostic block algebra (numpy for
  verification, cvxpy for solving); :func:`data_scale`, :func:`verify_all`, :func:`to_original_coordinates` —
  the scale, a-posteriori verification and change of coordinates shared by the robust LMIs.

cvxpy is imported inside the functions only.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.numerics.lmi import verify_definite
from fdi_cli.numerics.timedomain import TimeDomain


def _is_expr(x) -> bool:
    return hasattr(x, "is_constant") and hasattr(x, "value") and not isinstance(x, np.ndarray)


def bmat(rows):
    """``np.block`` for arrays; :func:`fdi_cli.numerics.affine.bmat` as soon as one block is an affine expression
    of :mod:`fdi_cli.numerics.affine`, ``cp.bmat`` when one is a cvxpy expression."""
    from fdi_cli.numerics.affine import Affine
    from fdi_cli.numerics.affine import bmat as affine_bmat

    if any(isinstance(b, Affine) for r in rows for b in r):
        return affine_bmat(rows)
    if any(_is_expr(b) for r in rows for b in r):
        import cvxpy as cp

        return cp.bmat(rows)
    return np.block([[np.asarray(b, float) for b in r] for r in rows])


def symm(M):
    return (M + M.T) / 2


def Z(r, c):
    return np.zeros((r, c))


def I(k):  # noqa: E743 - block algebra reads better with I
    return np.eye(k)


def domain(discrete: bool) -> TimeDomain:
    """The time domain of a block structure (the LMIs here do not depend on the sampling time)."""
    return TimeDomain.of(discrete, 1.0)


def brl_blocks(P, PA, PB, C, D, g, discrete: bool, squared: bool) -> list[list]:
    """Block rows of the BRL matrix that must be ≺ 0 (:meth:`~fdi_cli.numerics.timedomain.TimeDomain.bounded_real_blocks`:
    Lemma 7.8 CT, Lemma 7.9 DT). ``squared``: g = γ², h = 1 (the form of (8.29)); else the "γ-form" g = h = γ of (8.6).
    """
    return domain(discrete).bounded_real_blocks(P, PA, PB, C, D, g, 1.0 if squared else g)


def extended_brl_blocks(P, G, GA, GB, C, D, g, discrete: bool, eps=None) -> list[list]:
    """Block rows of the *extended* (dilated) BRL that must be ≺ 0, with a slack G decoupled from P
    (:meth:`~fdi_cli.numerics.timedomain.TimeDomain.extended_bounded_real_blocks`).

    DT: since G + Gᵀ − P ⪯ G P⁻¹ Gᵀ, a congruence with diag(G⁻¹, I, I, I) and a Schur complement give the BRL of
    Lemma 7.9; CT: it implies the BRL of Lemma 7.8 with the same P, for any fixed ε > 0. Both are affine in
    (P, A, B, C, D) for a fixed G, so vertex matrices P_i with one G certify ‖·‖∞ < γ on the whole polytope with the
    parameter-dependent P(β) = Σ βᵢ P_i (constant β). ``GA``, ``GB`` are passed as products so that the designs can
    use Y = G L.
    """
    return domain(discrete).extended_bounded_real_blocks(P, G, GA, GB, C, D, g, eps)


def robustify(rows: list[list], Lm_rows: list, Nm_cols: list, eps) -> list[list]:
    """Lemma 8.1 (a): append the ``[Lm; −εI]`` row/column and add ``ε Nmᵀ Nm``.

    ``Lm_rows[i]`` is the block of Lm in block row i (None = zero), ``Nm_cols[j]`` the block of Nm in
    block column j (None = zero). The result ≺ 0 implies ``M0 + Lm Δ Nm + (·)ᵀ ≺ 0`` for all ΔᵀΔ ≤ I.
    """
    sizes = [r[i].shape[0] for i, r in enumerate(rows)]
    q = next(L.shape[1] for L in Lm_rows if L is not None)
    p = next(N.shape[0] for N in Nm_cols if N is not None)
    Nf = [N if N is not None else Z(p, s) for N, s in zip(Nm_cols, sizes)]
    out = []
    for i, r in enumerate(rows):
        new = []
        for j, b in enumerate(r):
            if np.any(Nf[i]) and np.any(Nf[j]):
                b = b + eps * (Nf[i].T @ Nf[j])
            new.append(b)
        new.append(Lm_rows[i] if Lm_rows[i] is not None else Z(sizes[i], q))
        out.append(new)
    out.append([(L.T if L is not None else Z(q, s)) for L, s in zip(Lm_rows, sizes)] + [-eps * I(q)])
    return out


def neg_def(M, margin: float):
    """cvxpy constraint sym(M) ⪯ −margin I."""
    k = M.shape[0]
    return symm(M) << -margin * np.eye(k)


def data_scale(*mats) -> float:
    """The largest absolute entry of the matrices (None and empty ones skipped): the scale of the LMI data."""
    vals = [float(np.max(np.abs(M))) for M in mats if M is not None and np.size(M)]
    return max(vals + [1e-300]) if vals else 1.0


def verify_all(mats: dict, tol: float | None = None) -> dict:
    """Verify every (name -> (numeric matrix, sign)) and return name -> relative margin."""
    out = {}
    for name, (M, sign) in mats.items():
        out[name] = verify_definite(M, name, sign, rtol=tol)
    return out


def strict_input_weight(M0: np.ndarray, w, g: float) -> float:
    """The smallest g' ≥ g for which ``M0 − g'·J_w`` is negative definite in floating point, J_w the identity on the
    blocks ``w`` where g enters (the BRL in the γ²-form: g = γ² enters only as −gI on the input block; in the γ-form
    of (8.6) g = γ enters as −gI on the input and the output blocks).

    An LMI solution verifies within a relative tolerance (``lmi_verify_rtol``), so the returned γ² need not make the
    matrix ≺ 0; a certificate must. With the other blocks M0_rr ≺ 0, ``M0 − g'J_w ≺ 0`` ⟺ g' > λ_max(M0_ww −
    M0_wr M0_rr⁻¹ M0_rw) (Schur complement), so the bound is raised to that value (a bound only when it holds
    strictly, Ding 2008, Lemmas 7.8–7.9 and 8.1).

    Parameters
    ----------
    M0 : ndarray
        The numeric LMI matrix at g = 0 (symmetric up to rounding).
    w : slice or ndarray of int
        Rows/columns where g enters as −gI.
    g : float
        The solver's g = γ².

    Returns
    -------
    float
        g' with λ_max(M0 − g'J_w) < 0.

    Raises
    ------
    NumericsError
        When the blocks other than w are not negative definite (the Lyapunov matrix itself fails: no γ helps).
    """
    from fdi_cli.errors import NumericsError

    S = (M0 + M0.T) / 2
    k = S.shape[0]
    w_idx = np.arange(k)[w]
    r = np.setdiff1d(np.arange(k), w_idx)
    Srr = S[np.ix_(r, r)]
    top = float(np.linalg.eigvalsh(Srr)[-1]) if r.size else -1.0
    if not top < 0:
        raise NumericsError(f"the LMI solution holds only within the verification tolerance: the blocks other than "
                            f"the input block have λ_max = {top:.3e} ≥ 0, so it certifies no bound")
    Swr = S[np.ix_(w_idx, r)]
    schur = S[np.ix_(w_idx, w_idx)] - Swr @ np.linalg.solve(Srr, Swr.T)
    out = max(g, float(np.linalg.eigvalsh((schur + schur.T) / 2)[-1]))
    J = np.zeros(k)
    J[w_idx] = 1.0
    for _ in range(60):
        if np.linalg.eigvalsh(S - out * np.diag(J))[-1] < 0:
            return out
        out = out * (1 + 1e-9) + np.finfo(float).tiny
    raise NumericsError("the LMI solution holds only within the verification tolerance and no larger γ makes it strict")


def to_original_coordinates(T: np.ndarray, M: np.ndarray) -> np.ndarray:
    """A Lyapunov-type matrix found in the coordinates x̃ = T⁻¹x, in the original ones: T⁻ᵀ M T⁻¹."""
    Ti = np.linalg.inv(T)
    return Ti.T @ M @ Ti


__all__ = ["I", "Z", "bmat", "brl_blocks", "data_scale", "domain", "extended_brl_blocks", "neg_def", "robustify", "symm",
           "strict_input_weight", "to_original_coordinates", "verify_all"]
