"""Shared helpers of the isolation/identification tests: noise-free simulation of a generator on a
plant (internal form, ZOH at plant.ts) with known input and single faults."""

from __future__ import annotations

import numpy as np

from fdi_cli.model.internal import internal_form
from fdi_cli.simulate.assembly import discretise
from fdi_cli.simulate.lti import simulate


def simulate_faults(plant, gen, fault_cols, fault_signals, u=None, ts=None, controller=None):
    """r (runs, N, nr) for fault signals (runs, N) injected in E_f/F_f column ``fault_cols[i]`` of run i.

    u: (N, ku) known input shared by all runs (default zero; the reference if ``controller``, which
    closes the loop as in the pipeline's installation); d, w, v are zero (noise-free)."""
    if controller is not None:
        from fdi_cli.simulate.assembly import assemble

        asm = assemble(plant, controller, gen)
        runs, N = fault_signals.shape
        ref, fsl, ro = asm.inputs["ref"], asm.inputs["f"], asm.outputs["r"]
        cols = list(range(ref.start, ref.stop)) + list(range(fsl.start, fsl.stop))
        nref = ref.stop - ref.start
        U = np.zeros((runs, N, len(cols)))
        if u is not None:
            U[:, :, :nref] = u[:, :nref][None] if u.shape[1] >= nref else 0.0
        for i, c in enumerate(fault_cols):
            U[i, :, nref + c] = fault_signals[i]
        return simulate(asm.system.columns(cols), U)[:, :, ro]
    form = internal_form(plant, gen)
    ts = ts or plant.ts
    sysd = discretise(form.system, ts)
    runs, N = fault_signals.shape
    ku = plant.ku
    us = form.slices["u"]
    fs = form.slices["f"]
    cols = list(range(us.start, us.stop)) + list(range(fs.start, fs.stop))
    U = np.zeros((runs, N, len(cols)))
    if u is not None:
        U[:, :, :ku] = u[None]
    for i, c in enumerate(fault_cols):
        U[i, :, ku + c] = fault_signals[i]
    return simulate(sysd.columns(cols), U)


def random_fault_signals(rng, runs, t, scale=1.0):
    """Steps or ramps with random onset in [0.2, 0.5] T and random magnitude/sign."""
    N = t.size
    out = np.zeros((runs, N))
    T = t[-1]
    onsets = rng.uniform(0.2, 0.5, runs) * T
    for i in range(runs):
        mag = scale * rng.uniform(0.5, 2.0) * rng.choice([-1, 1])
        on = t >= onsets[i]
        if rng.random() < 0.5:
            out[i, on] = mag
        else:
            out[i, on] = mag * (t[on] - onsets[i]) / T * 4
    return out, onsets
