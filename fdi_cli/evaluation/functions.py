"""Evaluation functions over trailing windows (Ding 2008, Sec. 9.3, eqs. 9.1–9.15).

For residuals r of shape (runs, N, n_r) and a window of N_w samples:

* ``peak``:    J(k) = ‖r(k)‖₂ (an alarm at any instant is the sup over the window)
* ``rms``:     J(k) = ( (1/N_w) Σ_{j=k−N_w+1}^{k} ‖r(j)‖₂² )^{1/2}
* ``average``: J(k) = ‖ (1/N_w) Σ_{j=k−N_w+1}^{k} r(j) ‖₂

Samples before the start count as zero (the installation starts at rest). Computed with
cumulative sums: O(N) per run, vectorised over runs.
"""

from __future__ import annotations

import numpy as np

FUNCTIONS = ("rms", "peak", "average")


def _trailing_sum(x: np.ndarray, nw: int) -> np.ndarray:
    """Σ over the trailing window along axis 1 (zero-padded at the start)."""
    c = np.cumsum(x, axis=1)
    out = c.copy()
    if nw < x.shape[1]:
        out[:, nw:] -= c[:, :-nw]
    return out


def evaluate(r: np.ndarray, function: str, nw: int, options: dict | None = None) -> np.ndarray:
    """J(k) for every run and sample, shape (runs, N). ``options`` are function-specific."""
    if r.ndim == 2:
        r = r[None]
    nw = max(int(nw), 1)
    if function == "peak":
        return np.sqrt((r ** 2).sum(axis=2))
    if function == "rms":
        return np.sqrt(np.maximum(_trailing_sum((r ** 2).sum(axis=2), nw), 0.0) / nw)
    if function == "average":
        return np.sqrt((_trailing_sum(r, nw) ** 2).sum(axis=2)) / nw
    raise ValueError(f"unknown evaluation function {function!r}")
