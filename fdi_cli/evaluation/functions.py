"""Evaluation functions over trailing windows (Ding 2008, Sec. 9.3, eqs. 9.1–9.15; Sec. 10.2.5).

For residuals r of shape (runs, N, n_r) and a window of N_w samples:

* ``peak``:    J(k) = ‖r(k)‖₂ (an alarm at any instant is the sup over the window)        (9.1–9.3)
* ``rms``:     J(k) = ( (1/N_w) Σ_{j=k−N_w+1}^{k} ‖r(j)‖₂² )^{1/2}                      (9.14–9.15)
* ``average``: J(k) = ‖ (1/N_w) Σ_{j=k−N_w+1}^{k} r(j) ‖₂                              (9.9–9.11)
* ``trend``:   J(k) = ‖Δr(k)‖₂ / ts_unit with Δr(k) = r(k) − r(k−1) (9.8), or the filtered derivative
  (p/(αp+1)) r of (9.6) discretised exactly for a held r (option ``trend_filter: α`` [s])
* ``chi2``:    J(k) = Σ_{j=k−N_w+1}^{k} r(j)ᵀ W r(j), W = ``weight`` (default I). With W = Σ_r⁻¹ and a white
  Gaussian residual this is χ²(n_r N_w) under H0 (Sec. 10.2.3, 10.4.1); the ``chi2`` threshold method
  computes the quantile for whatever W and colour the residual has.

Options (``evaluation.options``):

* ``forgetting: λ`` (0 < λ < 1) replaces the sliding window by exponential forgetting, the recursive
  form of Sec. 9.3/10.2.5: S(k) = λ S(k−1) + (1 − λ) x(k) for the mean-type functions (average, rms, chi2
  — normalised to DC gain 1, so λ = 1 − 1/N_w has the memory of the window; the book's un-normalised
  (9.13) r̄(k+1) = (1−β) r̄(k) + r(k) is ``normalise: false``);
* ``window_samples: N`` overrides the window (samples) for this function;
* ``weight``: the chi2 weight matrix (n_r × n_r).

Samples before the start count as zero (the installation starts at rest). Sliding windows are computed
with cumulative sums, O(N) per run, vectorised over runs; :class:`OnlineEvaluator` is the recursive
per-sample form used on line (ring buffer, O(n_r) per sample and run).
"""

from __future__ import annotations

import numpy as np

FUNCTIONS = ("rms", "peak", "average", "trend", "chi2")


def _trailing_sum(x: np.ndarray, nw: int) -> np.ndarray:
    """Σ over the trailing window along axis 1 (zero-padded at the start)."""
    c = np.cumsum(x, axis=1)
    out = c.copy()
    if nw < x.shape[1]:
        out[:, nw:] -= c[:, :-nw]
    return out


def _forget(x: np.ndarray, lam: float, normalise: bool = True) -> np.ndarray:
    """S(k) = λ S(k−1) + g x(k) along axis 1, g = 1 − λ (normalised) or 1; by scipy.signal.lfilter."""
    from scipy.signal import lfilter

    g = (1.0 - lam) if normalise else 1.0
    return lfilter([g], [1.0, -lam], x, axis=1)


def squared_norms(x: np.ndarray) -> np.ndarray:
    """‖x(k)‖² over the last axis: ``(x ** 2).sum(axis=-1)`` with the same bits, about four times faster.

    numpy adds a last axis shorter than 8 from left to right (its pairwise summation starts at 8 elements),
    and so does this loop over the few residual components, without the reduction's per-element overhead
    (``tests/evaluation/test_squared_norms.py`` compares them bit for bit); 8 or more components go to numpy.

    Parameters
    ----------
    x : ndarray
        Residuals, e.g. (runs, N, n_r).

    Returns
    -------
    ndarray
        Σ_j x[..., j]², the shape of ``x`` without its last axis.
    """
    k = x.shape[-1]
    if not 0 < k < 8:
        return (x ** 2).sum(axis=-1)
    out = x[..., 0] ** 2
    for j in range(1, k):
        out += x[..., j] ** 2
    return out


def weight_matrix(options: dict | None, nr: int) -> np.ndarray:
    W = (options or {}).get("weight")
    if W is None:
        return np.eye(nr)
    if isinstance(W, str):
        # programming error: the pipeline resolves weight: auto before evaluating
        raise ValueError("evaluation.options.weight: auto must be resolved to Σ_r⁻¹ by prepare_options() "
                         "before evaluating (pipeline hook)")
    W = np.asarray(W, dtype=float).reshape(nr, nr)
    return (W + W.T) / 2


def evaluate(r: np.ndarray, function: str, nw: int, options: dict | None = None) -> np.ndarray:
    """J(k) for every run and sample, shape (runs, N). ``options`` are function-specific."""
    if r.ndim == 2:
        r = r[None]
    opts = options or {}
    nw = max(int(opts.get("window_samples") or nw), 1)
    lam = opts.get("forgetting")
    norm = opts.get("normalise", True)
    if function == "peak":
        return np.sqrt(squared_norms(r))
    if function == "rms":
        e = squared_norms(r)
        if lam is not None:
            return np.sqrt(np.maximum(_forget(e, float(lam), norm), 0.0))
        return np.sqrt(np.maximum(_trailing_sum(e, nw), 0.0) / nw)
    if function == "average":
        if lam is not None:
            return np.sqrt(squared_norms(_forget(r, float(lam), norm)))
        return np.sqrt(squared_norms(_trailing_sum(r, nw))) / nw
    if function == "trend":
        alpha = opts.get("trend_filter")
        ts = float(opts.get("ts") or 1.0)
        if alpha is None:
            dr = np.diff(r, axis=1, prepend=0.0)
            return np.sqrt(squared_norms(dr)) / ts
        from scipy.signal import lfilter

        # (p/(αp+1)) r = (1/α)(r − x), x' = (r − x)/α; exact ZOH: x(k+1) = a x(k) + (1−a) r(k), a = e^{−ts/α}
        a = float(np.exp(-ts / float(alpha)))
        x = lfilter([0.0, 1.0 - a], [1.0, -a], r, axis=1)
        return np.sqrt(squared_norms(r - x)) / float(alpha)
    if function == "chi2":
        W = weight_matrix(opts, r.shape[2])
        q = np.einsum("rni,ij,rnj->rn", r, W, r)
        if lam is not None:
            return _forget(q, float(lam), norm)
        return _trailing_sum(q, nw)
    raise ValueError(f"unknown evaluation function {function!r}")  # programming error: the spec schema enumerates them


class OnlineEvaluator:
    """Recursive, per-sample evaluation for ``runs`` parallel residual streams (on-line form of Sec. 9.3).

    ``step(r_k)`` with r_k of shape (runs, n_r) returns J(k) (runs,). Sliding windows keep a ring buffer of
    the last N_w per-sample terms and a running sum (O(n_r) per sample and run); forgetting needs only
    the state. Matches :func:`evaluate` sample by sample (up to round-off of the running sums).
    """

    def __init__(self, function: str, nw: int, options: dict | None, nr: int, runs: int):
        self.function, self.opts = function, dict(options or {})
        self.nw = max(int(self.opts.get("window_samples") or nw), 1)
        self.lam = self.opts.get("forgetting")
        self.norm = self.opts.get("normalise", True)
        self.W = weight_matrix(self.opts, nr)
        width = nr if function == "average" else 1
        self.buf = np.zeros((self.nw, runs, width))
        self.acc = np.zeros((runs, width))
        self.prev = np.zeros((runs, nr))
        self.k = 0

    def _term(self, r):
        if self.function == "average":
            return r
        if self.function == "rms":
            return (r ** 2).sum(axis=1, keepdims=True)
        return np.einsum("ri,ij,rj->r", r, self.W, r)[:, None]

    def step(self, r: np.ndarray) -> np.ndarray:
        f = self.function
        if f == "peak":
            return np.sqrt((r ** 2).sum(axis=1))
        if f == "trend":
            dr = r - self.prev
            self.prev = r.copy()
            return np.sqrt((dr ** 2).sum(axis=1)) / float(self.opts.get("ts") or 1.0)
        x = self._term(r)
        if self.lam is not None:
            g = (1 - self.lam) if self.norm else 1.0
            self.acc = self.lam * self.acc + g * x
            s = self.acc
        else:
            i = self.k % self.nw
            self.acc += x - self.buf[i]
            self.buf[i] = x
            s = self.acc / (self.nw if f in ("rms", "average") else 1)
        self.k += 1
        if f == "rms":
            return np.sqrt(np.maximum(s[:, 0], 0.0))
        if f == "average":
            return np.sqrt((s ** 2).sum(axis=1))
        return s[:, 0]


def prepare_options(function: str, options: dict | None, form, plant) -> dict:
    """Resolve model-dependent evaluation options before evaluating (pipeline hook).

    ``chi2`` with ``weight: auto`` (the default for chi2) → W = Σ_r⁻¹, the inverse steady-state residual
    covariance under the declared noise (discrete Lyapunov equation on the internal form, Ding 2008,
    Sec. 11.1 eq. 11.8), so that the statistic is the whitened rᵀΣ_r⁻¹r of Secs. 10.2.3/10.4.1.
    """
    opts = dict(options or {})
    w = opts.get("weight")
    if function == "chi2" and (w is None or (isinstance(w, str) and w == "auto")):
        from fdi_cli.evaluation.statistical.chi2 import residual_covariance

        R0 = residual_covariance(form, plant)["R0"]
        opts["weight"] = np.linalg.pinv(R0, hermitian=True)
    if function == "trend" and opts.get("ts") is None and getattr(plant, "ts", None):
        opts["ts"] = float(plant.ts)
    return opts
