"""System norms and frequency-domain indices of an :class:`~fdi_cli.numerics.statespace.SS`.

Continuous time if ``sys.ts is None``, discrete otherwise. Every value is verified before it is
returned (Lyapunov residuals, a frequency-sweep lower bound for H∞, a Richardson error estimate for
the ℓ1/L1 integral); a failed verification raises :class:`~fdi_cli.errors.NumericsError`.

Definitions follow Ding 2008, Sec. 2/7 (H2, H∞), Sec. 7.2 (H− index: inf over ω of σ_min(G(jω))),
and the peak-to-peak (L∞/ℓ∞-induced) gain used for norm-based thresholds (Sec. 9.2, 11.1).

Unstable systems: the norms are only defined for stable transfer matrices. Unstable modes that are
uncontrollable or unobservable (typical of an internal form generator∘plant of an unstable plant)
are removed first by a stable/unstable decomposition; if an unstable part remains, the functions
raise NumericsError naming the poles.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.balancing import balance_ss
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import pole_scale, unstable_mask
from fdi_cli.numerics.statespace import SS, eigenvalues


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------
def _is_zero_system(sys: SS, rtol: float = 1e-12, ref: tuple[float, float] | None = None) -> bool:
    """Transfer identically zero: D = 0 and all Markov parameters C A^k B = 0 (k < n), scaled.

    ``ref`` = (‖B‖, ‖C‖) of the system this block was cut from: the Markov parameters are then
    measured relative to that scale (a block whose C is itself rounding noise must not be
    normalised up to unit size).
    """
    scale = max(np.abs(sys.D).max(initial=0.0), 0.0)
    if scale > 0:
        return False
    if sys.n == 0 or not np.any(sys.B) or not np.any(sys.C):
        return True
    b = balance_ss(sys)
    rho = float(np.max(np.abs(eigenvalues(b.A)))) or float(np.linalg.norm(b.A, 2)) or 1.0
    nb, nc = ref if ref is not None else (np.linalg.norm(b.B), np.linalg.norm(b.C))
    A, B, C = b.A / rho, b.B / max(nb, np.linalg.norm(b.B)), b.C / max(nc, np.linalg.norm(b.C))
    X = B
    for _ in range(b.n):
        if np.abs(C @ X).max() > rtol:
            return False
        X = A @ X
    return True


def stable_part(sys: SS, what: str = "norm") -> SS:
    """The system with unstable modes removed if they do not appear in the transfer matrix.

    Ordered real Schur form (stable block first), block diagonalisation by a Sylvester equation,
    then the unstable block's transfer must be identically zero (its Markov parameters vanish).

    Parameters
    ----------
    sys : SS
        The system, ny × nu, order n (e.g. an internal form generator∘plant of an unstable plant).
    what : str
        The quantity being computed, named in the error message.

    Returns
    -------
    SS
        The same transfer matrix with the stable modes only (order ≤ n); ``sys`` itself if it is stable.

    Raises
    ------
    NumericsError
        If unstable poles appear in the transfer matrix (the poles are named).
    """
    if sys.n == 0:
        return sys
    p = sys.poles()
    bad = unstable_mask(p, sys.discrete)
    if not bad.any():
        return sys
    from scipy.linalg import schur, solve_sylvester

    b = balance_ss(sys)
    scale = pole_scale(p)
    T, Z, k = schur(b.A, output="real", sort=lambda x: not unstable_mask(x, sys.discrete, scale=scale))
    n = sys.n
    Bz, Cz = Z.T @ b.B, b.C @ Z
    if k == 0:
        A22, B2, C2 = T, Bz, Cz
        As, Bs, Cs = np.zeros((0, 0)), np.zeros((0, sys.n_inputs)), np.zeros((sys.n_outputs, 0))
    else:
        A11, A12, A22 = T[:k, :k], T[:k, k:], T[k:, k:]
        # [I X; 0 I]^{-1} T [I X; 0 I] block diagonal  <=>  A11 X - X A22 + A12 = 0
        X = solve_sylvester(A11, -A22, -A12)
        B1 = Bz[:k] - X @ Bz[k:]
        B2 = Bz[k:]
        C1 = Cz[:, :k]
        C2 = Cz[:, :k] @ X + Cz[:, k:]
        As, Bs, Cs = A11, B1, C1
    unstable = SS(A22, B2, C2, np.zeros_like(sys.D), sys.ts)
    if not _is_zero_system(unstable, rtol=1e-9, ref=(float(np.linalg.norm(b.B)), float(np.linalg.norm(b.C)))):
        poles = np.linalg.eigvals(A22)
        raise NumericsError(
            f"{what} undefined: the system is unstable (poles {np.array2string(poles, precision=4)} "
            f"{sys.domain.unstable_region} appear in the transfer matrix)"
        )
    del n
    return SS(As, Bs, Cs, sys.D, sys.ts)


def _sigma(G: np.ndarray) -> np.ndarray:
    if G.shape[1] == 0 or G.shape[2] == 0:
        return np.zeros((G.shape[0], 0))
    return np.linalg.svd(G, compute_uv=False)


# ---------------------------------------------------------------------------------------------
# frequency-domain helpers
# ---------------------------------------------------------------------------------------------
def frequency_grid(sys_list, n: int = 400) -> np.ndarray:
    """Log-spaced frequency grid [rad/s] covering the poles' magnitudes ±2 decades.

    Parameters
    ----------
    sys_list : SS or sequence of SS
    n : int
        Number of points.

    Returns
    -------
    ndarray
        Increasing frequencies. For discrete systems the grid ends at the Nyquist frequency π/ts
        (of the smallest ts) and the pole magnitudes are those of the equivalent s = ln(z)/ts.
    """
    if isinstance(sys_list, SS):
        sys_list = [sys_list]
    mags = []
    nyq = math.inf
    for s in sys_list:
        p = s.domain.continuous_poles(s.poles())
        nyq = min(nyq, s.domain.nyquist)
        m = np.abs(p)
        mags.extend(m[m > 1e-12 * max(1.0, m.max(initial=0.0))].tolist())
    if mags:
        lo, hi = min(mags) / 100.0, max(mags) * 100.0
    else:
        lo, hi = 1e-2, 1e2
    if math.isfinite(nyq):
        hi = nyq
        lo = min(lo, hi / 1e4)
    if lo >= hi:
        lo = hi / 1e4
    return np.logspace(math.log10(lo), math.log10(hi), int(n))


def sigma_over_frequency(sys: SS, omega) -> np.ndarray:
    """Singular values of G(jω) (or G(e^{jω ts})), descending (Ding 2008, Sec. 7.2).

    Parameters
    ----------
    sys : SS
        The system, ny × nu.
    omega : array_like
        Frequencies [rad/s], shape (k,).

    Returns
    -------
    ndarray
        Shape (k, min(ny, nu)), each row descending.
    """
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    return _sigma(balance_ss(sys).at_frequencies(omega))


# ---------------------------------------------------------------------------------------------
# H-infinity
# ---------------------------------------------------------------------------------------------
def hinf_norm(sys: SS, sweep_points: int = 400, zero_test: bool = True) -> float:
    """H∞ norm sup_ω σ_max(G(jω)) (Ding 2008, Sec. 2.1/7.1), by slycot ab13dd.

    The value is checked against a frequency-sweep lower bound; when ab13dd misses a peak (seen on
    non-minimal realisations) the Hamiltonian iteration (Boyd–Balakrishnan / Bruinsma–Steinbuch)
    starting from that bound gives the norm.

    Parameters
    ----------
    sys : SS
        The system, ny × nu; unstable modes must cancel in the transfer matrix (:func:`stable_part`).
    sweep_points : int
        Points of the verifying frequency sweep.
    zero_test : bool
        Return 0.0 for an identically zero system (Markov parameters at rounding level relative to the
        realisation's ‖B‖, ‖C‖). ``False`` skips that test, for a caller that has decided by a scale-free test
        that the transfer is not zero: on a stiff realisation a low-frequency transfer can have negligible
        Markov parameters and a large DC gain, and its norm is never below its own frequency response.

    Returns
    -------
    float
        The norm; 0.0 for an identically zero system (with ``zero_test``).

    Raises
    ------
    NumericsError
        If the transfer matrix is unstable (the poles are named) or slycot fails.

    Notes
    -----
    The value is computed once per content of (A, B, C, D, ts) and options (a small cache of the pure function):
    the robust designs ask for the norms of the same vertex systems in every piece of a polytope that shares them.
    """
    mats = [np.ascontiguousarray(getattr(sys, k), dtype=float) for k in "ABCD"]
    return _hinf_norm_cached(tuple(M.shape for M in mats), tuple(M.tobytes() for M in mats), sys.ts, sweep_points,
                             zero_test)


@lru_cache(maxsize=64)
def _hinf_norm_cached(shapes: tuple, blobs: tuple, ts, sweep_points: int, zero_test: bool) -> float:
    A, B, C, D = (np.frombuffer(b, dtype=float).reshape(sh) for sh, b in zip(shapes, blobs))
    return _hinf_norm(SS(A, B, C, D, ts), sweep_points, zero_test)


def _hinf_norm(sys: SS, sweep_points: int, zero_test: bool) -> float:
    """:func:`hinf_norm`, computed."""
    if zero_test and _is_zero_system(sys):
        return 0.0
    st = stable_part(sys, "H-infinity norm")
    if st.n == 0:
        return float(np.linalg.norm(st.D, 2)) if st.D.size else 0.0
    st = balance_ss(st)
    core = _minimal_core(st) if st.n >= HINF_MINIMAL_ORDER else st
    if core.n == 0:
        return max(float(np.linalg.norm(st.D, 2)) if st.D.size else 0.0, _sweep_lower_bound(st, sweep_points))
    # slycot directly, as control.linfnorm calls it (python-control's import costs seconds)
    from slycot import ab13dd
    from slycot.exceptions import SlycotError

    try:
        gpeak, _ = ab13dd("D" if core.discrete else "C", "I", "S", "D" if np.any(core.D) else "Z", core.n,
                          core.n_inputs, core.n_outputs, core.A, np.eye(core.n), core.B, core.C, core.D, 1e-10)
    except (SlycotError, RuntimeError, ValueError, np.linalg.LinAlgError) as exc:  # slycot failure
        raise NumericsError(f"H-infinity norm: slycot ab13dd failed ({exc})") from exc
    gpeak = float(gpeak)
    if not np.isfinite(gpeak):
        raise NumericsError("H-infinity norm: slycot returned a non-finite value for a stable system")
    lb = _sweep_lower_bound(st, sweep_points)  # on the full realisation: checks the reduction too
    if gpeak < lb * (1.0 - 1e-6):
        # ab13dd can miss a peak on non-minimal realisations (seen on fdf ∘ three-tank): fall back
        # to the Hamiltonian two-step iteration from the sweep's lower bound, which is exact.
        return _hinf_bbbs(st, lb)
    return gpeak


#: order from which :func:`hinf_norm` runs ab13dd on the minimal realisation (orthogonal staircase) of the
#: stable part: a generator composed with a plant has about twice the order of its transfer matrices, and
#: ab13dd's cost grows like n³ per Hamiltonian (smaller systems keep their given realisation)
HINF_MINIMAL_ORDER = 60


def _minimal_core(st: SS) -> SS:
    from fdi_cli.numerics.staircase import minimal_reduction

    r = minimal_reduction(st.A, st.B, st.C)
    return SS(r.A, r.B, r.C, st.D, st.ts)


def _sweep_lower_bound(st: SS, points: int) -> float:
    """max σ_max over ω = 0 and a log grid of ``points`` frequencies (and ‖D‖ at ω → ∞, continuous)."""
    w = np.concatenate([[0.0], frequency_grid(st, points)])
    lb = float(np.max(sigma_over_frequency(st, w)[:, 0])) if min(st.D.shape) else 0.0
    return max(lb, float(np.linalg.norm(st.D, 2))) if st.domain.boundary_at_infinity else lb


def bilinear_to_continuous(st: SS) -> SS:
    """Bilinear map z = (1 + s)/(1 − s): the continuous-time system with the same H∞ norm and stability.

    Parameters
    ----------
    st : SS
        A discrete-time system with no pole at z = −1, ny × nu, order n.

    Returns
    -------
    SS
        The continuous-time system, same sizes.
    """
    from fdi_cli.numerics.hinf_batch import bilinear_matrices

    return SS(*bilinear_matrices(st.A, st.B, st.C, st.D))


def _hinf_bbbs(st: SS, lower: float, rtol: float = 1e-9, maxit: int = 60) -> float:
    """H∞ norm by the Boyd–Balakrishnan / Bruinsma–Steinbuch iteration on the Hamiltonian.

    γ exceeds the norm iff H(γ) has no eigenvalue on the imaginary axis. Starting from a lower
    bound, each step evaluates σ_max at the midpoints of the imaginary-axis intervals and raises
    the bound; it stops when H((1 + 2 rtol) γ) has no imaginary eigenvalue.
    """
    c = bilinear_to_continuous(st) if st.discrete else st
    A, B, C, D = c.A, c.B, c.C, c.D
    # start from a sweep over the pole frequencies: a start at σ_max(D) makes H(γ) ill-conditioned
    w0 = np.concatenate([[0.0], frequency_grid(c, 400)])
    gamma = max(lower, float(np.max(sigma_over_frequency(c, w0)[:, 0])), float(np.linalg.norm(D, 2)), 1e-300)
    for _ in range(maxit):
        g = gamma * (1 + 2 * rtol)
        R = g * g * np.eye(D.shape[1]) - D.T @ D
        S = g * g * np.eye(D.shape[0]) - D @ D.T
        Ri = np.linalg.inv(R)
        Ah = A + B @ Ri @ D.T @ C
        H = np.block([[Ah, B @ Ri @ B.T], [-C.T @ (g * g * np.linalg.inv(S)) @ C, -Ah.T]])
        ev = np.linalg.eigvals(H)
        scale = max(1.0, float(np.max(np.abs(ev))))
        w = np.abs(ev[np.abs(ev.real) < defaults["imag_axis_rtol"] * scale].imag)  # candidates; midpoints verify them
        if w.size == 0:
            return float(g)
        w = np.unique(np.concatenate([[0.0], w]))  # σ_max may exceed γ on [0, ω_1]
        mids = (w[:-1] + w[1:]) / 2 if w.size > 1 else w
        val = float(np.max(sigma_over_frequency(c, mids)[:, 0]))
        if val <= gamma * (1 + rtol):
            return float(g)
        gamma = val
    raise NumericsError("H-infinity norm: the Hamiltonian iteration did not converge")


# ---------------------------------------------------------------------------------------------
# H2 and generalised H2
# ---------------------------------------------------------------------------------------------
def _gramian(st: SS) -> np.ndarray:
    P, r, scale = st.domain.lyapunov(st.A, st.B @ st.B.T)
    P = (P + P.T) / 2
    if not np.all(np.isfinite(P)):
        raise NumericsError("Lyapunov equation: non-finite solution")
    if r > defaults["lyapunov_rtol"] * max(scale, np.finfo(float).tiny):
        raise NumericsError(f"Lyapunov equation: relative residual {r / scale:.2e} exceeds {defaults['lyapunov_rtol']:g}")
    ev = np.linalg.eigvalsh(P) if P.size else np.zeros(0)
    if ev.size and ev.min() < -defaults["psd_rtol"] * max(ev.max(), 1e-300):
        raise NumericsError(f"Lyapunov equation: gramian not positive semidefinite (λmin = {ev.min():.3e})")
    return P


def h2_norm(sys: SS) -> float:
    """H2 norm from the controllability gramian (Ding 2008, Sec. 2.1, (7.4)).

    Continuous: ‖G‖₂² = tr(C P Cᵀ), A P + P Aᵀ + B Bᵀ = 0; it is infinite when D ≠ 0.
    Discrete: ‖G‖₂² = tr(C P Cᵀ + D Dᵀ), A P Aᵀ − P + B Bᵀ = 0. The Lyapunov solution is verified.

    Parameters
    ----------
    sys : SS
        The system, ny × nu; unstable modes must cancel in the transfer matrix.

    Returns
    -------
    float
        The norm; ``math.inf`` for a continuous-time system with feedthrough.

    Raises
    ------
    NumericsError
        If the transfer matrix is unstable or the Lyapunov solution does not verify.
    """
    if _is_zero_system(sys):
        return 0.0
    if sys.domain.boundary_at_infinity and np.any(sys.D):  # ‖G(jω)‖ → ‖D‖ ≠ 0 as ω → ∞
        return math.inf
    st = balance_ss(stable_part(sys, "H2 norm"))
    M = st.domain.h2_output_gramian(st.C, _gramian(st) if st.n else np.zeros((0, 0)), st.D)
    return math.sqrt(max(float(np.trace(M)), 0.0))


def generalised_h2_norm(sys: SS) -> float:
    """Generalised H2 norm (L2 → L∞ peak gain), used for peak thresholds under energy-bounded
    disturbances (Ding 2008, Sec. 9.2).

    sqrt(λmax(C P Cᵀ)) continuous (D = 0), sqrt(λmax(C P Cᵀ + D Dᵀ)) discrete, P the controllability gramian.

    Parameters
    ----------
    sys : SS
        The system, ny × nu; unstable modes must cancel in the transfer matrix.

    Returns
    -------
    float
        The gain; ``math.inf`` for a continuous-time system with feedthrough (unbounded).

    Raises
    ------
    NumericsError
        If the transfer matrix is unstable or the Lyapunov solution does not verify.
    """
    if _is_zero_system(sys):
        return 0.0
    if sys.domain.boundary_at_infinity and np.any(sys.D):  # CT: an L2 input through D ≠ 0 has no bounded peak
        return math.inf
    st = balance_ss(stable_part(sys, "generalised H2 norm"))
    M = st.domain.h2_output_gramian(st.C, _gramian(st) if st.n else np.zeros((0, 0)), st.D)
    ev = np.linalg.eigvalsh((M + M.T) / 2) if M.size else np.zeros(1)
    return math.sqrt(max(float(ev.max()), 0.0))


# ---------------------------------------------------------------------------------------------
# peak-to-peak
# ---------------------------------------------------------------------------------------------
def peak_to_peak_details(sys: SS, rtol: float = 1e-6, max_samples: int = 2_000_000) -> dict:
    """The ℓ∞/L∞-induced gain max_i Σ_j ‖h_ij‖₁ with its numerical error estimate (Ding 2008, Sec. 9.2, 11.1).

    Continuous: h(t) = C e^{At} B integrated (trapezoid on a uniform grid fine enough for the fastest
    mode, Richardson estimate from the grid and its half) until the exponential tail bound is below
    ``rtol`` of the integral; the feedthrough adds |D_ij|. Discrete: Σ_k |h_ij(k)|, h(0) = D,
    h(k) = C A^{k-1} B, summed until the tail bound is below ``rtol``.

    Parameters
    ----------
    sys : SS
        The system, ny × nu; unstable modes must cancel in the transfer matrix.
    rtol : float
        Relative accuracy of the tail bound.
    max_samples : int
        The most impulse-response samples.

    Returns
    -------
    dict
        ``value``, ``error_estimate``, ``rtol``, ``horizon`` (s, or samples if discrete), ``samples``.

    Raises
    ------
    NumericsError
        If the transfer matrix is unstable, the response does not decay within ``max_samples`` or the
        integration error estimate is too large.
    """
    if _is_zero_system(sys):
        return {"value": 0.0, "error_estimate": 0.0, "rtol": rtol, "horizon": 0.0, "samples": 0}
    st = balance_ss(stable_part(sys, "peak-to-peak gain"))
    absD = np.abs(st.D)
    if st.n == 0:
        return {"value": float(absD.sum(axis=1).max()) if absD.size else 0.0, "error_estimate": 0.0,
                "rtol": rtol, "horizon": 0.0, "samples": 0}
    p = np.linalg.eigvals(st.A)
    if st.discrete:
        rho = float(np.max(np.abs(p)))
        total = absD.copy()
        X = st.B.copy()
        k = 0
        peak = 0.0
        while True:
            h = np.abs(st.C @ X)
            total += h
            peak = max(peak, float(h.max(initial=0.0)))
            k += 1
            X = st.A @ X
            # tail bound: ‖C A^k B‖ decays at least like rho^k (asymptotically)
            tail = float(np.abs(st.C @ X).max(initial=0.0)) / max(1e-300, 1.0 - rho)
            if k > st.n and tail <= rtol * max(float(total.sum(axis=1).max()), 1e-300):
                break
            if k > max_samples:
                raise NumericsError(f"peak-to-peak gain: impulse response not decayed after {k} samples (ρ = {rho:.6f})")
        val = float(total.sum(axis=1).max())
        return {"value": val, "error_estimate": tail, "rtol": rtol, "horizon": float(k), "samples": k}

    from scipy.linalg import expm

    fast = float(np.max(np.abs(p)))
    slow = float(np.min(-p.real))
    horizon = -math.log(rtol * 1e-2) / slow
    dt = min(0.02 / fast, horizon / 200.0)
    nsteps = int(math.ceil(horizon / dt))
    if nsteps > max_samples:
        nsteps = max_samples
        dt = horizon / nsteps
    Phi = expm(st.A * dt)
    X = st.B.copy()
    vals = np.empty((nsteps + 1, *st.D.shape))
    for k in range(nsteps + 1):
        vals[k] = np.abs(st.C @ X)
        X = Phi @ X
    def trap(v, h):
        return h * (v.sum(axis=0) - 0.5 * (v[0] + v[-1]))
    I1 = trap(vals, dt)
    I2 = trap(vals[::2], 2 * dt) if nsteps >= 4 else I1
    integral = I1 + (I1 - I2) / 3.0  # Richardson (trapezoid error ~ h^2)
    err = float(np.abs(I1 - I2).sum(axis=1).max()) / 3.0
    last = vals[-1].max()
    tail = float(last) / slow
    value = float((integral + absD).sum(axis=1).max())
    err += tail
    if err > max(1e-3, 100 * rtol) * max(value, 1e-300):
        raise NumericsError(f"peak-to-peak gain: integration error estimate {err:.2e} too large for value {value:.4g}")
    return {"value": value, "error_estimate": err, "rtol": rtol, "horizon": float(nsteps * dt), "samples": nsteps + 1}


def peak_to_peak_bound(sys: SS, rtol: float = 1e-6) -> float:
    """ℓ∞/L∞-induced norm max_i Σ_j ‖h_ij‖₁ (+|D_ij|) (Ding 2008, Sec. 9.2).

    The exact peak-to-peak gain of an LTI system (not a bound) up to the integration error of
    :func:`peak_to_peak_details`; the name reflects its use as the bound in peak thresholds.

    Parameters
    ----------
    sys : SS
        The system, ny × nu.
    rtol : float
        Relative accuracy (about ``rtol`` to 1e-4).

    Returns
    -------
    float
        The gain.

    Raises
    ------
    NumericsError
        As :func:`peak_to_peak_details`.
    """
    return float(peak_to_peak_details(sys, rtol)["value"])


# ---------------------------------------------------------------------------------------------
# H- index
# ---------------------------------------------------------------------------------------------
def hminus_details(sys: SS, omega=None, refine: bool = True) -> dict:
    """H− index by frequency sweep, with the frequency where the minimum occurs.

    Ding 2008, Sec. 7.2 (Def. of the H− index): inf over ω of σ_min(G(jω)), σ_min the smallest of the
    min(ny, nu) singular values. Without ``omega``: a dense log grid from :func:`frequency_grid`,
    plus ω = 0 and, continuous, ω → ∞ (σ_min(D)); discrete up to π/ts. A grid infimum is an upper
    bound of the true infimum; a bounded refinement around each of the lowest local grid minima
    (:data:`REFINED_MINIMA`) tightens it. Poles on the axis make σ_min unbounded there, which does not
    lower the infimum.

    Parameters
    ----------
    sys : SS
        The system, ny × nu.
    omega : array_like, optional
        The finite-band variant over exactly these frequencies [rad/s] (``band: "given"``).
    refine : bool
        Refine the grid minima (full band only).

    Returns
    -------
    dict
        ``value``, ``omega`` (where the minimum occurs; ``inf`` for ω → ∞), ``band`` ("full" or
        "given"), ``method``, ``points``.
    """
    given = omega is not None
    if _is_zero_system(sys):
        return {"value": 0.0, "omega": 0.0, "band": "given" if given else "full",
                "method": "frequency sweep", "points": 0}
    b = balance_ss(sys)
    if given:
        w = np.atleast_1d(np.asarray(omega, dtype=float))
    else:
        w = np.concatenate([[0.0], frequency_grid(b, 1200)])
    # drop frequencies on poles (the response is unbounded there)
    with np.errstate(all="ignore"):
        G = b.at_frequencies(w)
    finite = np.all(np.isfinite(G.reshape(G.shape[0], -1)), axis=1)
    sv = np.full(w.size, np.inf)
    if min(b.D.shape) == 0:
        return {"value": 0.0, "omega": 0.0, "band": "given" if given else "full", "method": "frequency sweep", "points": int(w.size)}
    if finite.any():
        sv[finite] = _sigma(G[finite])[:, -1]
    i = int(np.argmin(sv))
    val, wmin = float(sv[i]), float(w[i])
    if not given and b.domain.boundary_at_infinity:
        dmin = float(np.linalg.svd(b.D, compute_uv=False)[-1])
        if dmin < val:
            val, wmin = dmin, math.inf
    if refine and not given and math.isfinite(wmin) and w.size > 2:
        for j in lowest_local_minima(sv, REFINED_MINIMA):  # a notch between grid points may hold the infimum
            val, wmin = refine_sigma_min(b, w, j, val, wmin)
    return {"value": val, "omega": wmin, "band": "given" if given else "full",
            "method": "frequency sweep", "points": int(w.size)}


#: hminus_details refines the sweep around this many of the lowest local minima of the grid
REFINED_MINIMA = 5


def lowest_local_minima(values: np.ndarray, k: int) -> list[int]:
    """Indices of the (at most) ``k`` smallest local minima of a sampled curve, smallest first.

    Parameters
    ----------
    values : array_like
        The samples, shape (N,); non-finite samples are never minima.
    k : int
        How many minima.

    Returns
    -------
    list of int
        Indices into ``values``.
    """
    v = np.asarray(values, dtype=float)
    left = np.concatenate([[np.inf], v[:-1]])
    right = np.concatenate([v[1:], [np.inf]])
    idx = np.flatnonzero((v <= left) & (v <= right) & np.isfinite(v))
    return [int(j) for j in idx[np.argsort(v[idx], kind="stable")][:k]]


def refine_sigma_min(b: SS, w: np.ndarray, i: int, val: float, wmin: float) -> tuple[float, float]:
    """Bounded 1-D minimisation of σ_min(G(jω)) between the grid neighbours of the grid point w[i]
    (Ding 2008, Sec. 7.2, H− index).

    Parameters
    ----------
    b : SS
        The (balanced) system, ny × nu.
    w : ndarray
        The frequency grid [rad/s], shape (N,), increasing.
    i : int
        Index of the grid point to refine around.
    val, wmin : float
        The best value so far and its frequency.

    Returns
    -------
    tuple of float
        (value, frequency): the refined minimum if it is below ``val``, else (``val``, ``wmin``).
    """
    from fdi_cli.numerics.bounded_minimum import bounded_minimum

    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    if hi > lo:
        def f(x):
            g = b.at_frequencies(np.array([x]))
            return float(_sigma(g)[0, -1]) if np.all(np.isfinite(g)) else np.inf
        x, fx, converged = bounded_minimum(f, lo, hi, xatol=1e-10 * max(hi, 1e-300))
        if converged and fx < val:
            return fx, x
    return val, wmin


def hminus_index(sys: SS, omega=None) -> float:
    """Ding's H− index inf_ω σ_min(G(jω)) as a frequency-sweep value (Ding 2008, Sec. 7.2; see
    :func:`hminus_details`).

    Parameters
    ----------
    sys : SS
        The system, ny × nu.
    omega : array_like, optional
        Finite-band variant over these frequencies [rad/s].

    Returns
    -------
    float
        The index (an upper bound of the infimum, refined around the grid minima).
    """
    return float(hminus_details(sys, omega)["value"])


__all__ = [
    "bilinear_to_continuous", "frequency_grid", "generalised_h2_norm", "h2_norm", "hinf_norm", "hminus_details", "hminus_index",
    "lowest_local_minima", "refine_sigma_min",
    "peak_to_peak_bound", "peak_to_peak_details", "sigma_over_frequency", "stable_part",
]
