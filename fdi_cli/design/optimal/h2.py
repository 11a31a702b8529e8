"""H2-type designs (Ding 2008, Sec. 7.7 and 7.9.1).

* ``h2h2`` — H2/H2 design, Thm 7.7 (CT) / Cor. 7.4 (DT): sup_R ‖RḠ_f‖₂/‖RḠ_d‖₂ = λ_max^{1/2}(ω_opt),
  λ_max(ω) the largest generalised eigenvalue of (Ḡ_fḠ_f*, Ḡ_dḠ_d*)(jω) (7.159); R_opt = q_b v_max with
  an (ideal) band-pass q_b at ω_opt (7.160). The optimum is approached by a realisable narrow band-pass
  (second-order resonator, or first-order low-pass at ω_opt = 0) matching v_max at ω_opt — the
  realisation is **not in the book**. J_opt is reported as the *squared* ratio λ_max
  (as printed in Ex. 7.3) and as the ratio λ_max^{1/2}.
* ``h2-observer`` — H2-optimal observer gain, Thm 7.9 ((7.194)–(7.198), with the typo (7.198)
  E_f, F_f → E_d, F_d corrected); F_dF_dᵀ ≠ I is handled by the normalisation
  V = (F_dF_dᵀ)^{−1/2} of Remark 7.8.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.observer_parity.fdf import default_gain
from fdi_cli.design.optimal.unified import fdf_generator, unified_defect
from fdi_cli.design.registry import WRITING_FREE, Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS, series
from fdi_cli.spec.schema import F, Map, Num

H2H2_OPTIONS = Map({
    "omega_min": F(Num("lowest grid frequency [rad/s] (0 is always included)", exclusive_minimum=0)),
    "omega_max": F(Num("highest grid frequency [rad/s] (DT: at most π/ts)", exclusive_minimum=0)),
    "points": F(Num("number of grid frequencies", integer=True, minimum=20), default=2000),
    "bandwidth": F(Num("relative bandwidth of the realised band-pass (CT damping ζ; DT 1 − pole radius)",
                       exclusive_minimum=0, maximum=0.9), default=0.02),
})


def lambda_max_curve(plant, L, omega) -> tuple[np.ndarray, np.ndarray]:
    """λ_max(ω) of v(Ḡ_fḠ_f* − λḠ_dḠ_d*) = 0 and the row eigenvectors v_max(ω) (Thm 7.7 (7.159)), solved on the
    outputs normalised by the default measurement weight (fdf.output_normalisation N: the same λ, v = v_N N), so that
    the singularity test of Ḡ_dḠ_d* does not depend on the outputs' units."""
    from scipy.linalg import eigh

    from fdi_cli.design.observer_parity.fdf import output_normalisation

    N = output_normalisation(plant)
    ts = plant.time_domain.ts
    Ao = plant.A - L @ plant.C
    Gd = SS(Ao, plant.Ed - L @ plant.Fd, plant.C, plant.Fd, ts).at_frequencies(omega)
    Gf = SS(Ao, plant.Ef - L @ plant.Ff, plant.C, plant.Ff, ts).at_frequencies(omega)
    lam = np.empty(len(omega))
    vecs = np.empty((len(omega), plant.m), complex)
    for i, (gd, gf) in enumerate(zip(Gd, Gf)):
        gd, gf = N @ gd, N @ gf
        Md, Mf = gd @ gd.conj().T, gf @ gf.conj().T
        wd = np.linalg.eigvalsh(Md)
        if wd[0] <= 1e-12 * max(wd[-1], 1e-300):
            raise MethodNotApplicable("h2h2", f"Ḡ_d Ḡ_d* is singular at ω = {omega[i]:.4g} (a decoupling direction "
                                      "exists there: the H2/H2 ratio is unbounded) — use an exact-decoupling method")
        w, X = eigh((Mf + Mf.conj().T) / 2, (Md + Md.conj().T) / 2)
        lam[i] = w[-1]
        vecs[i] = X[:, -1].conj() @ N
    return lam, vecs


def bandpass(v: np.ndarray, w0: float, plant, bandwidth: float, wref: float) -> SS:
    """A stable real filter R (m → 1) with R(jω0) = v (DT: R(e^{jω0 ts}) = v), narrow around ω0."""
    m = v.size
    if plant.discrete:
        th = w0 * plant.ts
        rho = 1.0 - bandwidth
        if th < 1e-9 or abs(th - math.pi) < 1e-9:
            sgn = 1.0 if th < 1e-9 else -1.0
            # (1 − ρ)/(z − sgn ρ) · sgn  equals 1 at z = sgn
            return SS(np.array([[sgn * rho]]), (1 - rho) * sgn * v.real[None, :], np.array([[1.0]]),
                      np.zeros((1, m)), plant.ts)
        z0 = np.exp(1j * th)
        a1, a2 = -2 * rho * math.cos(th), rho * rho
        t = v * (z0 * z0 + a1 * z0 + a2)
        a = t.imag / math.sin(th)
        b = t.real - a * math.cos(th)
        return SS(np.array([[-a1, 1.0], [-a2, 0.0]]), np.vstack([a, b]), np.array([[1.0, 0.0]]),
                  np.zeros((1, m)), plant.ts)
    if w0 <= 0:
        wc = bandwidth * wref
        return SS(np.array([[-wc]]), wc * v.real[None, :], np.array([[1.0]]), np.zeros((1, m)))
    z = bandwidth
    a1, a2 = 2 * z * w0, w0 * w0
    t = v * (2j * z * w0 * w0)  # (α jω0 + β) = v · den(jω0)
    a = t.imag / w0
    b = t.real
    return SS(np.array([[-a1, 1.0], [-a2, 0.0]]), np.vstack([a, b]), np.array([[1.0, 0.0]]), np.zeros((1, m)))


def design_h2h2(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 7.7 / Cor. 7.4 (H2/H2), frequency sweep with local refinement."""
    from fdi_cli.numerics.bounded_minimum import bounded_minimum
    from fdi_cli.numerics.norms import frequency_grid

    reason = _h2h2_defect(plant)
    if reason:
        raise MethodNotApplicable("h2h2", reason)
    L = default_gain(plant)
    ts = plant.time_domain.ts
    ref = SS(plant.A - L @ plant.C, np.hstack([plant.Ed, plant.Ef]), plant.C, np.hstack([plant.Fd, plant.Ff]), ts)
    npts = int(opts.get("points", 2000))
    if plant.discrete:
        nyq = plant.time_domain.nyquist
        hi = min(float(opts.get("omega_max") or nyq), nyq)
        w = np.concatenate([np.linspace(0.0, hi, npts // 2), frequency_grid(ref, npts // 2)])
        w = np.unique(w[(w >= 0) & (w <= hi)])
    else:
        g = frequency_grid(ref, npts)
        lo = float(opts.get("omega_min") or g[0])
        hi = float(opts.get("omega_max") or g[-1])
        w = np.concatenate([[0.0], np.logspace(math.log10(lo), math.log10(hi), npts)])
    lam, vecs = lambda_max_curve(plant, L, w)
    i = int(np.argmax(lam))
    w_opt, J = float(w[i]), float(lam[i])
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    if hi > lo:
        f = lambda x: -lambda_max_curve(plant, L, np.array([x]))[0][0]  # noqa: E731
        x, fx, converged = bounded_minimum(f, lo, hi, xatol=1e-12 * max(hi, 1.0))
        if converged and -fx > J:
            w_opt, J = x, -fx
    v = lambda_max_curve(plant, L, np.array([w_opt]))[1][0]
    warnings = []
    if plant.time_domain.boundary_at_infinity and i == w.size - 1:  # DT: the grid ends at π/ts
        warnings.append("h2h2: λ_max(ω) is largest at the upper end of the grid; the H2/H2 optimum lies at high "
                        "frequency (raise omega_max)")
    p = np.abs(np.linalg.eigvals(plant.A - L @ plant.C))
    wref = float(np.min(p[p > 0])) if np.any(p > 0) else 1.0
    # the eigenvector's phase is arbitrary: rotate it so that its largest entry is real
    v = v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))]))
    bw = float(opts.get("bandwidth", 0.02))
    w_real = w_opt
    if (plant.discrete and w_opt * plant.ts < 1e-6) or (not plant.discrete and w_opt < 1e-6 * wref):
        w_real, v = 0.0, v.real + 0j  # G(0) is real: v_max is real up to the phase removed above
    R = bandpass(v, w_real, plant, bw, wref)
    if not R.is_stable():
        raise NumericsError("h2h2: the realised band-pass filter is not stable")
    gen = series(fdf_generator(plant, L, np.eye(plant.m)), R)
    checks = {"omega_opt": w_opt, "theta_opt": w_opt * plant.ts if plant.discrete else None,
              "claimed_J_opt_squared": J, "claimed_J_opt_ratio": math.sqrt(max(J, 0.0)),
              "v_max_real": v.real.tolist(), "v_max_imag": v.imag.tolist(), "grid_points": int(w.size)}
    notes = ["J_opt = λ_max(ω_opt) is the squared H2 ratio (Ding 2008, Ex. 7.3 prints 2.25 for ratio 1.5); the "
             "realised narrow band-pass approaches it as bandwidth → 0 (the book's ideal band-pass is not realisable)"]
    rg = ResidualGenerator(gen, "h2h2", opts, ("r1",), {"L": L, "v_max": np.vstack([v.real, v.imag]),
                                                         "omega": w, "lambda_max": lam})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


def _h2h2_defect(plant) -> str | None:
    from fdi_cli.design.observer_parity.fdf import detectability_defect

    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kd < plant.m:
        return (f"k_d = {plant.kd} < m = {plant.m}: Ḡ_dḠ_d* is singular, a decoupling direction exists — use an "
                "exact-decoupling method of Ch. 6 (e.g. uido)")
    if plant.kf == 0:
        return "the plant has no additive faults"
    return detectability_defect(plant.A, plant.C, plant.discrete)


# ---------------------------------------------------------------------------------------------
# h2-observer
# ---------------------------------------------------------------------------------------------
def _h2obs_defect(plant) -> str | None:
    base = unified_defect(plant)
    if base:
        return base
    if plant.discrete:  # A2 of Thm 7.9 also in DT
        sv = np.linalg.svd(plant.Fd, compute_uv=False)
        if sv.size < plant.m or sv[plant.m - 1] <= 1e-10 * max(sv[0], 1e-300):
            return "assumption A2 of Thm 7.9 fails: F_d lacks full row rank"
    return None


def design_h2_observer(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 7.9: L₂ minimising ‖C(pI − A + LC)⁻¹(E_d − LF_d)‖₂ (dynamic part), with the
    output normalisation V = (F_dF_dᵀ)^{−1/2} of Remark 7.8 (so that A2: F̃_dF̃_dᵀ = I holds)."""
    from fdi_cli.numerics.factorization import filter_riccati, inv_sqrt_psd
    from fdi_cli.numerics.norms import h2_norm

    reason = _h2obs_defect(plant)
    if reason:
        raise MethodNotApplicable("h2-observer", reason)
    V = inv_sqrt_psd(plant.Fd @ plant.Fd.T, "F_d F_dᵀ")
    Ct, Fdt = V @ plant.C, V @ plant.Fd
    try:
        ric = filter_riccati(plant.A, Ct, plant.Ed, Fdt, plant.discrete, "H2 observer Riccati (7.196)/(7.198)")
    except NumericsError as exc:
        raise MethodNotApplicable("h2-observer", str(exc)) from None
    L = ric.L @ V  # gain on y: L̃ (ỹ − C̃x̂) = L̃ V (y − C x̂)
    gen = fdf_generator(plant, L, V)
    claimed = math.sqrt(max(float(np.trace(Ct @ ric.P @ Ct.T)), 0.0))
    ts = plant.time_domain.ts
    dyn = SS(plant.A - L @ plant.C, plant.Ed - L @ plant.Fd, Ct, np.zeros((plant.m, plant.kd)), ts)
    got = h2_norm(dyn)
    # relative to the size the cost would have without optimisation (the optimum can be ≈ 0)
    ref = float(np.linalg.norm(Ct, 2) * np.linalg.norm(plant.Ed, 2)) / np.sqrt(max(float(np.linalg.norm(plant.A, 2)), 1e-12))
    diff = abs(got ** 2 - claimed ** 2)
    rel = diff / max(claimed ** 2, got ** 2, 1e-300)
    # relative 1e-6, or absolute: the trace is known to the Riccati solution's accuracy of the unoptimised cost
    if diff > 1e-6 * max(claimed ** 2, got ** 2) + defaults["riccati_rtol"] * ref ** 2:
        raise NumericsError(f"h2-observer: H2 norm of the dynamic part {got:.6g} differs from tr(C̃XC̃ᵀ)^½ = "
                            f"{claimed:.6g} (relative {rel:.2e})")
    checks = {**ric.checks(), "claimed_h2_dynamic": claimed, "h2_dynamic_from_lyapunov": got,
              "h2_dynamic_relative_difference": rel}
    names = tuple(f"r{i + 1}" for i in range(plant.m))
    rg = ResidualGenerator(gen, "h2-observer", opts, names, {"L": L, "V": V, "riccati_solution": ric.P})
    notes = ["the H2 cost is that of the dynamic part C(pI − A + LC)⁻¹(E_d − LF_d) (Remark 7.7); the feedthrough "
             "F_d adds a constant"]
    if plant.discrete:
        notes.append("DT: L is the one-step predictor gain (7.195)")
    return DesignResult(rg, checks=checks, notes=notes)


METHODS = [
    Method("h2h2", "Ding 2008, Sec. 7.7, Thm 7.7 / Cor. 7.4",
           "H2/H2 design: frequency of the largest generalised eigenvalue of (ḠfḠf*, ḠdḠd*), narrow band-pass",
           H2H2_OPTIONS, "k_d ≥ m with Ḡ_dḠ_d* ≻ 0 on the grid, (C, A) detectable, faults declared",
           _h2h2_defect, design_h2h2, priority=3,
           invariance=f"{WRITING_FREE}: the stabilising gain L is the default gain of fdf"),
    Method("h2-observer", "Ding 2008, Sec. 7.9.1, Thm 7.9",
           "H2-optimal observer gain for the disturbance (normalised by (F_dF_dᵀ)^{-1/2}, Remark 7.8)",
           Map({}), "as unified (A1–A3 of Thm 7.9): F_d full row rank, no boundary zeros, detectable",
           _h2obs_defect, design_h2_observer, priority=4, aliases=("h2_observer",)),
]

