"""Structural identifiability (Ding 2008, Def. 4.9; eqs. 4.38–4.43).

G_ξ = (A, E, C, F) with l columns is identifiable iff it has a stable and causal left inverse:
1. left-invertible: normal rank = l;
2. causal (proper) left inverse ⇔ rank F = l (strictly proper channels — actuator faults, θ_A,
   θ_B, θ_C — are never identifiable);
3. stable: the invariant zeros of the **minimal** realisation lie in Re s < 0 (|z| < 1). Zeros of
   a non-minimal realisation (e.g. sensor faults E = 0, F = I: the book's Example 4.3 pencil drops
   rank at the eigenvalues of A) are decoupling zeros and are removed by minreal first.
θ_D enters as the feedthrough columns D_i (fault signal θ·u); θ_A is only approximately
identifiable (4.43), θ_B/θ_C are strictly proper, so sets containing them are not identifiable.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.analysis.normal_ranks import shared_normal_rank
from fdi_cli.numerics.linalg import rank_info
from fdi_cli.numerics.stability import is_stable
from fdi_cli.numerics.zeros import transmission_zeros


def _channels(plant, faults):
    n, m = plant.n, plant.m
    E, F, blockers = [], [], []
    for f in faults:
        if f.additive:
            e, fcol = plant.fault_columns(f)
            E.append(np.asarray(e, float))
            F.append(np.asarray(fcol, float))
        else:
            if any(M is not None and np.any(M) for M in (f.dA, f.dB, f.dC)):
                blockers.append(f.name)
            if f.dD is not None and np.any(f.dD):
                D = np.asarray(f.dD, float).reshape(m, -1)
                E.append(np.zeros((n, D.shape[1])))
                F.append(D)
    E = np.hstack(E) if E else np.zeros((n, 0))
    F = np.hstack(F) if F else np.zeros((m, 0))
    return E, F, blockers


def identifiability(plant, faults=None, rtol=None, points=5, seed=0) -> dict:
    """Identifiability of one fault set (default: all faults) with the deciding numbers."""
    faults = list(plant.faults if faults is None else faults)
    names = [f.name for f in faults]
    rt = 1e-9 if rtol is None else rtol
    E, F, blockers = _channels(plant, faults)
    l = E.shape[1]
    out = {"faults": names, "columns": int(l)}
    if not faults:
        out.update({"identifiable": True, "note": "empty fault set"})
        return out
    if blockers:
        out.update({"identifiable": False, "left_invertible": None, "causal": False,
                    "reason": f"multiplicative faults {blockers} act through dA/dB/dC: strictly proper or only "
                              "approximately identifiable (Ding 2008, eqs. 4.39–4.43)"})
        return out
    if l == 0:
        out.update({"identifiable": False, "reason": "faults enter nowhere"})
        return out
    nr = shared_normal_rank(plant.A, E, plant.C, F, rtol=rt, points=points, seed=seed)
    rF = rank_info(F, rt) if F.size else None
    left_inv = nr.rank == l
    causal = bool(rF is not None and rF.rank == l)
    out.update({"left_invertible": bool(left_inv), "normal_rank": int(nr.rank), "deciding": nr.to_dict(),
                "rank_F": int(rF.rank) if rF else 0, "causal": causal})
    if not (left_inv and causal):
        out["identifiable"] = False
        out["reason"] = ("not left-invertible (normal rank < number of fault columns)" if not left_inv
                         else "no causal inverse: rank F < number of faults (strictly proper channel)")
        return out
    z = transmission_zeros(plant.A, E, plant.C, F)
    stable = is_stable(z, plant.discrete, zeros=True)
    out["zeros_minimal"] = [[float(x.real), float(x.imag)] for x in z]
    out["stable_inverse"] = stable
    out["identifiable"] = stable
    if not stable:
        out["reason"] = "the minimal realisation has unstable invariant zeros: no stable inverse"
    return out


def identifiability_report(plant, groups=None, rtol=None, points=5, seed=0) -> dict:
    """All faults, each single fault, and user groups (Example 4.3 style)."""
    res = {"all": identifiability(plant, None, rtol, points, seed)}
    res["single"] = {f.name: identifiability(plant, [f], rtol, points, seed)["identifiable"] for f in plant.faults}
    gr = {}
    for g in groups or []:
        fs = [plant.fault(x) for x in g]
        gr[",".join(g)] = identifiability(plant, fs, rtol, points, seed)
    res["groups"] = gr
    return res


__all__ = ["identifiability", "identifiability_report"]
