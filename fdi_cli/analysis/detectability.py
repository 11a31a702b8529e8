"""Structural fault detectability (Ding 2008, Def. 4.1, Thm 4.1) and excitation (Defs 4.3–4.5).

A fault ξ is detectable iff its transfer matrix G_ξ(p) ≢ 0 (normal rank ≥ 1). Realisations
: additive f_i: (A, E_f,i, C, F_f,i); multiplicative θ with (dA, dB, dC, dD):
([[A, dA], [0, A]], [dB; B], [C, dC], dD) — the fault signal is θ·u, so these need excitation
(u ≠ 0), and constant input directions in the null space of all Markov parameters never excite θ.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.analysis.normal_ranks import shared_normal_rank
from fdi_cli.numerics.linalg import null_space, rank_info
from fdi_cli.numerics.zeros import scale_realisation


def fault_realisation(plant, fault):
    """(A_G, E_G, C_G, F_G) of G_ξ (Ding 2008, eqs. 4.6–4.10)."""
    n, m, ku = plant.n, plant.m, plant.ku
    A = np.asarray(plant.A, float)
    if fault.additive:
        E, F = plant.fault_columns(fault)
        return A, np.asarray(E, float), np.asarray(plant.C, float), np.asarray(F, float)
    dA = np.zeros((n, n)) if fault.dA is None else np.asarray(fault.dA, float).reshape(n, n)
    dB = np.zeros((n, ku)) if fault.dB is None else np.asarray(fault.dB, float).reshape(n, ku)
    dC = np.zeros((m, n)) if fault.dC is None else np.asarray(fault.dC, float).reshape(m, n)
    dD = np.zeros((m, ku)) if fault.dD is None else np.asarray(fault.dD, float).reshape(m, ku)
    if not np.any(dA) and not np.any(dC):  # θ_B / θ_D only: n states suffice
        return A, dB, np.asarray(plant.C, float), dD
    AG = np.block([[A, dA], [np.zeros((n, n)), A]])
    EG = np.vstack([dB, np.asarray(plant.B, float)])
    CG = np.hstack([np.asarray(plant.C, float), dC])
    return AG, EG, CG, dD


def fault_kind(fault) -> str:
    if fault.additive:
        return f"additive ({fault.kind})"
    parts = [nm for nm, M in (("theta_A", fault.dA), ("theta_B", fault.dB), ("theta_C", fault.dC), ("theta_D", fault.dD))
             if M is not None and np.any(M)]
    return "multiplicative (" + ("+".join(parts) or "no matrices") + ")"


def non_exciting_directions(AG, EG, CG, FG, rtol=1e-9) -> np.ndarray:
    """Constant input directions u0 with G_ξ(p) u0 ≡ 0: null space of [F; CE; CAE; ...; CA^{n-1}E]
    (all Markov parameters; computed on the scaled realisation). Columns, orthonormal (Ding 2008,
    Sec. 4.2, Def. 4.3)."""
    sr = scale_realisation(AG, EG, CG, FG)
    blocks = [sr.D]
    X = sr.B
    for _ in range(sr.A.shape[0]):
        blocks.append(sr.C @ X)
        X = sr.A @ X
    M = np.vstack(blocks)
    # columns of B̂ were scaled by 1/α only (uniform): null space in the original input coordinates
    return null_space(M, rtol) if M.size else np.eye(EG.shape[1])


def detectability(plant, rtol=None, points=5, seed=0) -> dict:
    """Per fault: detectable (Thm 4.1), normal rank with deciding numbers, excitation requirement."""
    out = {}
    for f in plant.faults:
        AG, EG, CG, FG = fault_realisation(plant, f)
        if EG.size == 0 or (not np.any(EG) and not np.any(FG)) or (not np.any(CG) and not np.any(FG)):
            nr = None
            rank = 0
        else:
            nr = shared_normal_rank(AG, EG, CG, FG, rtol=rtol, points=points, seed=seed)
            rank = nr.rank
        d = {"kind": fault_kind(f), "detectable": rank >= 1, "normal_rank": int(rank),
             "deciding": nr.to_dict() if nr is not None else {"note": "fault enters nowhere (zero channel)"}}
        if not f.additive:
            d["needs_excitation"] = True
            if rank >= 1:
                N = non_exciting_directions(AG, EG, CG, FG)
                d["non_exciting_constant_inputs"] = [[float(x) for x in col] for col in N.T]
                d["note"] = ("the fault signal is θ·u: effect only under excitation (u ≠ 0, Sec. 4.2); "
                             "constant inputs in the listed directions never excite it")
            else:
                d["non_exciting_constant_inputs"] = [[float(x) for x in col] for col in np.eye(plant.ku).T]
        else:
            d["needs_excitation"] = False
        out[f.name] = d
    return out


__all__ = ["detectability", "fault_kind", "fault_realisation", "non_exciting_directions"]
del rank_info
