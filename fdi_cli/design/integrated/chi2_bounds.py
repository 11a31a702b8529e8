"""χ² bounds of the FAR and FDR of the GLR-type statistic of a residual window (Ding 2008, Sec. 12.4), the
stochastic variant of the integrated design (:mod:`fdi_cli.design.integrated.far_fdr`)."""

from __future__ import annotations


def chi2_far_bound(m_r: int, s: int, noncentrality: float, threshold: float | None = None,
                   normalised: bool = False) -> float:
    """FAR bound of the statistic r_{k−s,k}ᵀ Σ̃⁻¹ r_{k−s,k} (Ding 2008, Sec. 12.4):

    (12.85) α ≤ 1 − P(χ²(m_r(s+1), δ²_{r_d}) ≤ δ²_{r_d}) (``threshold`` None: J_th = δ²_{r_d});
    (12.88) α ≤ 1 − P(χ²(m_r(s+1), δ²_{r_d}) ≤ J_th) for a given threshold (e.g. from (12.59));
    (12.86) ``normalised``: the book's statement for the statistic divided by δ²_{r_d},
    α ≤ 1 − P(χ²(m_r(s+1), 1) ≤ 1) (normalising also scales the non-centrality).
    """
    from scipy.stats import ncx2

    df = int(m_r) * (int(s) + 1)
    if normalised:
        return float(ncx2.sf(1.0, df, 1.0))
    nc = float(noncentrality)
    jt = nc if threshold is None else float(threshold)
    if nc <= 0:
        from scipy.stats import chi2

        return float(chi2.sf(jt, df))
    return float(ncx2.sf(jt, df, nc))


def chi2_fdr(m_r: int, s: int, fault_noncentrality: float, threshold: float) -> float:
    """FDR of the χ² statistic for a fault adding non-centrality δ²_f (12.87): P(χ²(m_r(s+1), δ²_f) > J_th)."""
    from scipy.stats import ncx2

    return float(ncx2.sf(float(threshold), int(m_r) * (int(s) + 1), float(fault_noncentrality)))
