"""Known inputs, fault shapes, bounded random disturbances and Gaussian noise on a sample grid.

All generators are vectorised over Monte Carlo runs and seeded through a numpy ``Generator``.
Disturbances are scaled to their declared bound so that every simulated run respects it:
``l2`` — the energy ∫‖d‖² dt (Σ‖d_k‖² for discrete plants) equals bound²;
``peak`` — max_t ‖d(t)‖₂ equals the bound (Euclidean norm, as Ding 2008, Sec. 9.4).
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import SpecError


def time_grid(duration: float, ts: float) -> np.ndarray:
    n = int(np.floor(duration / ts + 1e-9)) + 1
    return np.arange(n) * ts


def _per_channel(v, nu):
    v = np.atleast_1d(np.asarray(v, dtype=float))
    return np.full(nu, v[0]) if v.size == 1 else v


def known_input(spec_input: dict | None, t: np.ndarray, nu: int, rng: np.random.Generator) -> np.ndarray:
    """The known input u (or reference w) as an (N, nu) array."""
    N = t.size
    inp = spec_input or {"kind": "zero"}
    kind = inp.get("kind", "zero")
    if nu == 0 or kind == "zero":
        return np.zeros((N, nu))
    offset = _per_channel(inp["offset"], nu) if inp.get("offset") is not None else np.zeros(nu)
    if kind == "step":
        on = (t >= (inp.get("start") or 0.0))[:, None]
        return on * _per_channel(inp["value"], nu)[None, :]
    if kind == "sine":
        amp = _per_channel(inp["amplitude"], nu)
        return offset + amp * np.sin(2 * np.pi * inp["frequency"] * t)[:, None]
    if kind == "prbs":
        amp = _per_channel(inp["amplitude"], nu)
        hold = max(1, int(round(inp["period"] / (t[1] - t[0] if N > 1 else 1.0))))
        nblk = -(-N // hold)
        levels = rng.choice([-1.0, 1.0], size=(nblk, nu))
        return offset + amp * np.repeat(levels, hold, axis=0)[:N]
    if kind == "table":
        tt, vals = inp["time"], inp["values"]
        return np.column_stack([np.interp(t, tt, vals[:, j]) for j in range(nu)])
    raise ValueError(f"unknown input kind {kind}")  # programming error: the spec schema enumerates them


def fault_signal(scenario: dict, t: np.ndarray) -> np.ndarray:
    """f(t) of one scenario (zero before its start), shape (N,)."""
    t0 = scenario["start"]
    tau = t - t0
    on = tau >= -1e-12
    shape = scenario.get("shape", "step")
    mag = scenario.get("magnitude")
    if shape == "step":
        f = np.full(t.size, mag)
    elif shape == "ramp":
        slope = scenario.get("slope")
        if slope is None:
            slope = mag / scenario["duration"]
        f = slope * np.maximum(tau, 0.0)
        if scenario.get("duration") is not None:
            f = np.minimum(np.abs(f), abs(slope) * scenario["duration"]) * np.sign(slope)
    elif shape == "sine":
        f = mag * np.sin(2 * np.pi * scenario["frequency"] * tau)
    elif shape == "pulse":
        f = np.where(tau < scenario["duration"], mag, 0.0)
    else:
        raise ValueError(f"unknown fault shape {shape}")  # programming error: the spec schema enumerates them
    return np.where(on, f, 0.0)


def disturbance_signals(groups, t: np.ndarray, runs: int, rng: np.random.Generator,
                        energy_dt: float, out: np.ndarray | None = None) -> np.ndarray:
    """Random d for every run, (runs, N, k_d), each group scaled to meet its bound with equality.

    ``energy_dt`` is the measure of one sample in the energy (ts for continuous plants, 1 for
    discrete ones). Piecewise-constant random levels held for ~N/50 samples. ``out``: an array of that
    shape to write into (the groups' columns cover it), else a new one.
    """
    N = t.size
    kd = sum(len(g.cols) for g in groups)
    out = np.zeros((runs, N, kd)) if out is None else out
    hold = max(1, N // 50)
    nblk = -(-N // hold)
    for g in groups:
        k = len(g.cols)
        if g.signal == "constant":
            sig = rng.standard_normal((runs, 1, k))
            if g.bound_kind != "peak":  # a peak is that of the one value; an energy sums all N samples
                sig = np.repeat(sig, N, axis=1)
        elif g.signal == "sine":
            freq = rng.uniform(0.5, 10.0, (runs, 1, k)) / max(t[-1], 1e-12)
            phase = rng.uniform(0, 2 * np.pi, (runs, 1, k))
            sig = np.sin(2 * np.pi * freq * t[None, :, None] + phase)
        else:
            levels = rng.uniform(-1.0, 1.0, (runs, nblk, k))
            sig = np.repeat(levels, hold, axis=1)[:, :N]
        if g.bound_kind == "peak":
            peak = np.sqrt((sig ** 2).sum(axis=2)).max(axis=1)
            sig = sig * (g.bound / np.maximum(peak, 1e-300))[:, None, None]
        elif g.bound_kind == "l2":
            energy = np.sqrt((sig ** 2).sum(axis=(1, 2)) * energy_dt)
            sig = sig * (g.bound / np.maximum(energy, 1e-300))[:, None, None]
        else:
            raise SpecError(f"plant.disturbances.{g.name}", "has no bound; it cannot be simulated")
        out[:, :, g.cols[0]:g.cols[0] + k] = sig  # the columns of a group are consecutive (plant_section)
    return out


def gaussian_noise(cov: np.ndarray | None, runs: int, N: int, rng: np.random.Generator,
                   out: np.ndarray | None = None) -> np.ndarray:
    """Zero-mean white Gaussian samples with covariance ``cov`` (PSD allowed), (runs, N, q); written into
    ``out`` of that shape if given."""
    if cov is None or cov.size == 0:
        return np.zeros((runs, N, 0)) if out is None else out
    w, V = np.linalg.eigh((cov + cov.T) / 2)
    S = V * np.sqrt(np.clip(w, 0.0, None))[None, :]
    return np.matmul(rng.standard_normal((runs, N, cov.shape[0])), S.T, out=out)
