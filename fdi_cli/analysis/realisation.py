"""The realisation the structural tests see: what the transfer matrices of the fault and disturbance
channels determine, and nothing else.

Detectability, isolability, identifiability, decoupling existence and the fault signatures are
properties of the transfer matrices G_yd and G_yf (Ding 2008, Ch. 4 and Sec. 6.2). Computed on the
Rosenbrock pencil of a non-minimal realisation they are not: a mode that d and f cannot excite, or one
the outputs cannot see, is an input- or output-decoupling zero of the pencil, and at s = 0 it reads as
a DC zero of G_yf (strong signatures lost). So before any verdict the plant is reduced to the minimal
realisation of [d, f] → y (orthogonal staircase, :func:`fdi_cli.numerics.staircase.minimal_reduction`);
the removed modes are reported.

The u-channel takes no part in these tests for additive faults (u is known and compensated), so modes
that only u excites are removed as well; the reduced plant's B is zero and must not be used. A fault
on B or D (θ_B, θ_D: Φ = [ΔB; ΔD], constant) enters through its ΔB columns, which are kept among the
channels. A multiplicative fault on A or C needs the state coordinates of the spec (Φ(p) depends on
(pI − A)⁻¹B), so such plants are analysed as given, with a note.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fdi_cli.numerics.staircase import minimal_reduction


def _uses_state(f) -> bool:
    return (f.dA is not None and np.any(f.dA)) or (f.dC is not None and np.any(f.dC))


def _modes(ev: np.ndarray) -> list[list[float]]:
    return [[float(z.real), float(z.imag)] for z in np.sort_complex(ev)]


def structural_realisation(plant, rtol: float = 1e-9):
    """(plant_r, info): ``plant`` reduced to the minimal realisation of its d- and f-channels.

    ``info``: ``n`` (spec), ``n_structural`` (reduced), ``removed`` {``not_excited``: eigenvalues of
    the modes d and f cannot excite, ``unobservable``: of the modes y cannot see}, ``channels``,
    ``reduced`` (bool) and ``note`` (why not reduced). Faults keep their names and columns; the θ_B
    matrices are mapped (ΔB_r = L ΔB).
    """
    info = {"n": plant.n, "n_structural": plant.n, "channels": "d, f", "reduced": False,
            "removed": {"not_excited": [], "unobservable": []}, "rtol": float(rtol),
            "variable": "z" if plant.discrete else "s"}
    if plant.n == 0:
        return plant, info
    if any(_uses_state(f) for f in plant.multiplicative_faults):
        n = plant.n
        mats = [(f.dA, f.dB, f.dC) for f in plant.multiplicative_faults]
        ins = [plant.B, plant.Ed, plant.Ef] + [np.asarray(M, float).reshape(n, -1) for a, b, _ in mats
                                               for M in (a, b) if M is not None]
        outs = [plant.C] + [np.asarray(c, float).reshape(-1, n) for _, _, c in mats if c is not None]
        full = minimal_reduction(plant.A, np.hstack(ins), np.vstack(outs), rtol)
        if full.n < n:
            info["note"] = (f"not reduced although only {full.n} of {n} states are excited and seen: a "
                            "multiplicative fault on A or C is defined in the spec's state coordinates; the "
                            "verdicts are those of this realisation")
        return plant, info
    Ed, Ef = np.asarray(plant.Ed, float), np.asarray(plant.Ef, float)
    dBs = [np.asarray(f.dB, float).reshape(plant.n, plant.ku) for f in plant.multiplicative_faults
           if f.dB is not None]
    red = minimal_reduction(plant.A, np.hstack([Ed, Ef, *dBs]), plant.C, rtol)
    info["removed"] = {"not_excited": _modes(red.uncontrollable), "unobservable": _modes(red.unobservable)}
    if red.n == plant.n:
        return plant, info
    if red.n == 0:  # static d- and f-channels: the rank tests keep the given states (they see none)
        info["note"] = "not reduced: no mode is both excited by d or f and seen by y (static channels)"
        return plant, info
    info["n_structural"], info["reduced"] = red.n, True
    L = red.L
    faults = tuple(replace(f, dB=None if f.dB is None else L @ np.asarray(f.dB, float).reshape(plant.n, plant.ku))
                   for f in plant.faults)
    reduced = replace(plant, A=red.A, B=np.zeros((red.n, plant.ku)), C=red.C, Ed=L @ Ed, Ef=L @ Ef,
                      states=tuple(f"z{i + 1}" for i in range(red.n)), faults=faults,
                      Bw=None if plant.Bw is None else L @ np.asarray(plant.Bw, float))
    return reduced, info


def reduction_warning(info: dict) -> str | None:
    """One line for the check's warnings when modes were removed (None otherwise)."""
    if not info["reduced"]:
        return info.get("note")
    parts = []
    for key, what in (("not_excited", "not excited by d or f"), ("unobservable", "unobservable from y")):
        ev = info["removed"][key]
        if ev:
            shown = ", ".join(f"{complex(*z):.4g}".replace("+0j", "").strip("()") for z in ev[:4])
            parts.append(f"{len(ev)} {what} ({info['variable']} = {shown}{', …' if len(ev) > 4 else ''})")
    return (f"structural verdicts use the minimal realisation of the d and f channels ({info['n_structural']} of "
            f"{info['n']} states): removed {' and '.join(parts)}")


__all__ = ["reduction_warning", "structural_realisation"]
