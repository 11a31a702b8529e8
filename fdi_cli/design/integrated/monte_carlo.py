"""Simulation of an integrated design's residual energy: the Monte Carlo check of its norm-based FAR and FDR
(Ding 2008, Defs. 12.5, 12.7; the probabilistic reading of :mod:`fdi_cli.design.integrated.far_fdr`), and the
simulation grid, ZOH discretisation, worst-case signals and L2 energies that the comparison at the same FAR
(:mod:`fdi_cli.design.integrated.comparison`) shares."""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.base import DesignResult
from fdi_cli.numerics.statespace import SS


def stable_residual(sys: SS) -> SS:
    """The residual transfer with cancelled unstable plant modes removed (:func:`~fdi_cli.numerics.norms.stable_part`)."""
    from fdi_cli.numerics.norms import stable_part

    return stable_part(sys, "residual energy")


def _decay_and_speed(systems) -> tuple[float, float]:
    slow, fast = math.inf, 0.0
    for s in systems:
        p = s.poles()
        # not TimeDomain.continuous_poles: a deadbeat pole z = 0 counts here as a very fast mode (ln 1e-300 / ts)
        if s.discrete and p.size:
            p = np.log(np.where(np.abs(p) > 1e-300, p, 1e-300).astype(complex)) / s.ts
        if p.size:
            slow = min(slow, float(np.min(-p.real)))
            fast = max(fast, float(np.max(np.abs(p))))
    if not math.isfinite(slow) or slow <= 0:
        slow = 1.0
    return slow, max(fast, slow)


def sim_grid(systems, duration: float | None = None, ts: float | None = None, settle: float | None = None):
    """(ts, N_signal, N_total): sample time, samples of the test signal, and of the run with a settling
    tail (signals are zero after N_signal, so ‖r‖₂ over the run is the infinite-horizon L2 norm up to
    e^{−8}). Discrete systems keep their own ts."""
    disc = [s for s in systems if s.discrete]
    slow, fast = _decay_and_speed(systems)
    settle = settle if settle is not None else min(12.0 / slow, 1e4)
    duration = duration if duration is not None else max(4.0 * settle, 10.0)
    if disc:
        ts = disc[0].ts
    elif ts is None:
        ts = min(0.05 / fast, (duration + settle) / 2000.0)
        ts = max(ts, (duration + settle) / 4e5)
    n_sig = int(round(duration / ts))
    n_tot = n_sig + int(math.ceil(settle / ts))
    return float(ts), n_sig, n_tot


def l2_energy(Y: np.ndarray, dt: float) -> np.ndarray:
    """‖y‖₂ per run, (Σ_k ‖y_k‖² dt)^½; Y of shape (runs, N, q)."""
    return np.sqrt(np.maximum((np.asarray(Y) ** 2).sum(axis=(1, 2)) * dt, 0.0))


def _peak_direction(sys: SS, smallest: bool) -> tuple[float, np.ndarray, float]:
    """(ω, v, σ): frequency and right singular vector of the largest (or, ``smallest``, the smallest
    of the min(ny, nu)) singular value, by grid + bounded refinement."""
    from fdi_cli.numerics.bounded_minimum import bounded_minimum
    from fdi_cli.numerics.norms import frequency_grid

    w = np.concatenate([[0.0], frequency_grid(sys, 800)])
    w = w[w <= sys.domain.nyquist]
    G = sys.at_frequencies(w)
    k = min(sys.n_outputs, sys.n_inputs) - 1
    sv = np.linalg.svd(G, compute_uv=False)[:, k if smallest else 0]
    i = int(np.argmin(sv) if smallest else np.argmax(sv))

    def f(x):
        s = np.linalg.svd(sys.at_frequencies(np.array([x]))[0], compute_uv=False)
        return s[k] if smallest else -s[0]

    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    wbest = float(w[i])
    if hi > lo:
        x, _, converged = bounded_minimum(f, lo, hi, xatol=1e-10 * max(hi, 1e-12))
        if converged and f(x) < f(wbest):
            wbest = x
    g = sys.at_frequencies(np.array([wbest]))[0]
    _, s, Vh = np.linalg.svd(g)
    j = k if smallest else 0
    return wbest, Vh[j].conj(), float(s[j])


def worst_case_signal(sys: SS, ts: float, n_sig: int, smallest: bool = False) -> np.ndarray:
    """A unit-energy input (N, nu) in the direction of the largest (``smallest``: least) gain of
    ``sys``: a sinusoid at the extremal frequency in the singular direction, tapered (Hann) edges."""
    w, v, _ = _peak_direction(sys, smallest)
    t = np.arange(n_sig) * ts
    if w * ts < 1e-12 or not np.any(np.abs(v.imag) > 1e-12) and w == 0.0:
        sig = np.outer(np.ones(n_sig), v.real if np.linalg.norm(v.real) > 0 else np.abs(v))
    else:
        sig = np.real(np.exp(1j * w * t)[:, None] * v[None, :])
    taper = np.ones(n_sig)
    nt = max(1, n_sig // 20)
    ramp = 0.5 * (1 - np.cos(np.pi * np.arange(nt) / nt))
    taper[:nt], taper[-nt:] = ramp, ramp[::-1]
    sig = sig * taper[:, None]
    return sig / max(math.sqrt(float((sig ** 2).sum()) * sys.domain.sample_duration(ts)), 1e-300)


def clopper_pearson(k: int, n: int, level: float = 0.99) -> tuple[float, float]:
    from fdi_cli.numerics.tail_probabilities import beta_quantiles

    a = 1 - level
    lo = 0.0 if k == 0 else float(beta_quantiles(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta_quantiles(1 - a / 2, k + 1, n - k))
    return lo, hi


def monte_carlo_rates(plant, result: DesignResult, runs: int = 400, seed: int = 0, direction: str = "worst",
                      duration: float | None = None, ts: float | None = None) -> dict:
    """Empirical FAR and FDR of an integrated design against its norm-based values (checks).

    FAR: f = 0, d of unit energy scaled by ρ δ_d with ρ ~ U(0, 1) — ``direction`` ``worst`` (tapered
    sinusoid in the direction of ‖R Ḡ_d‖∞; by linearity one simulation serves every run, J = ρ δ_d J₁)
    or ``random`` (independent piecewise-constant random levels of
    :func:`fdi_cli.simulate.signals.disturbance_signals`, the bounded disturbances of the assessment);
    FDR: d = 0, f of the least detectable direction (``worst``) or random, with ‖f‖₂ = δ_f,min/U,
    U ~ U(0, 1] (the probabilistic reading of Def. 12.7, module docstring). Residuals are simulated on
    the composition generator ∘ plant (cancelled unstable plant modes removed, ZOH) with
    :func:`fdi_cli.simulate.lti.simulate`, the signals being followed by a settling tail so that
    J = ‖r‖₂ is the L2 norm on [0, ∞); J is compared with ``threshold_l2``. Returns the empirical
    rates with 99 % Clopper–Pearson intervals next to the norm-based ones.
    """
    from fdi_cli.model.internal import internal_form
    from fdi_cli.model.plant import DisturbanceGroup
    from fdi_cli.simulate.lti import simulate
    from fdi_cli.simulate.signals import disturbance_signals

    if direction not in ("worst", "random"):
        raise ValueError(f"direction must be worst or random, got {direction!r}")  # programming error: Python API argument (the spec schema checks it)
    ch = result.checks
    form = internal_form(plant, result.generator.system)
    Rd, Rf = stable_residual(form.block("d")), stable_residual(form.block("f"))
    slow, fast = _decay_and_speed([Rd, Rf])
    settle = min(12.0 / slow, 1e4)
    if direction == "worst":
        duration = duration if duration is not None else 4.0 * settle
    else:
        duration = duration if duration is not None else 2.0 * settle
        ts = ts if ts is not None else max(0.005 / fast, (duration + settle) / 20000.0)
    tsg, n_sig, n_tot = sim_grid([Rd, Rf], duration, ts, settle)
    edt = Rd.domain.sample_duration(tsg)  # Rd is discrete for a discrete plant
    Rd_d, Rf_d = Rd.c2d(tsg), Rf.c2d(tsg)
    rng = np.random.default_rng(seed)
    jth = float(ch["threshold_l2"])
    out = {"runs": runs, "direction": direction, "ts": tsg, "samples": n_tot, "threshold_l2": jth}

    def energies(sys_d, sys_c, k, smallest, scale):
        """J per run for inputs of unit energy times ``scale`` (runs,), and the gains ‖r‖/‖input‖."""
        if direction == "worst":
            U = np.zeros((1, n_tot, k))
            U[0, :n_sig] = worst_case_signal(sys_c, tsg, n_sig, smallest)
            j1 = float(l2_energy(simulate(sys_d, U), edt)[0]) / float(l2_energy(U, edt)[0])
            return j1 * scale, np.array([j1])
        grp = (DisturbanceGroup("all", tuple(range(k)), "l2", 1.0),)
        U = np.zeros((runs, n_tot, k))
        U[:, :n_sig] = disturbance_signals(grp, np.arange(n_sig) * tsg, runs, rng, edt)
        g = l2_energy(simulate(sys_d, U, chunk=min(runs, 256)), edt) / np.maximum(l2_energy(U, edt), 1e-300)
        return g * scale, g

    if plant.kd:
        rho = rng.uniform(0.0, 1.0, runs) * float(ch["delta_d"])
        J, g = energies(Rd_d, Rd, plant.kd, False, rho)
        k = int(np.sum(J > jth))
        out.update({"far_empirical": k / runs, "far_interval_99": clopper_pearson(k, runs),
                    "far_norm": ch["norm_far"], "disturbance_gain_max": float(np.max(g)),
                    "gamma": ch["gamma_Rd_hinf"]})
    size = float(ch["delta_f_min"]) / (1.0 - rng.uniform(0.0, 1.0, runs))  # δ_f,min / U, U ∈ (0, 1]
    Jf, g = energies(Rf_d, Rf, plant.kf, True, size)
    k = int(np.sum(Jf > jth))
    out.update({"fdr_empirical": k / runs, "fdr_interval_99": clopper_pearson(k, runs), "fdr_norm": ch["norm_fdr"],
                "fault_gain_min": float(np.min(g)), "xi": ch["xi_used_for_fdr"]})
    return out
