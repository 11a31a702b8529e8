"""Existence of perfect unknown-input decoupling (Ding 2008, Ch. 6, with the corrections noted below).

* PUIDP (Thm 6.1/6.2): rank[A − pI, E_d; C, F_d] < rank[A − pI, E_f, E_d; C, F_f, F_d] (normal ranks);
  per fault: rank[G_fi G_d] > rank G_d. Multiplicative faults use the additive rewrite (Sec. 3.5).
* Parity test (6.12) for s = σ_min, σ_min + 1, … and the minimum order, answered from the left Kronecker
  indices of the system pencils (the parity-space dimensions); on small plants a "solvable" verdict is
  confirmed by an actual parity vector v_s with v_s[H_o H_d] ≈ 0 and v_s H_f ≠ 0 (residuals reported);
  Thm 6.4: both verdicts must agree (else a warning).
* UIO (Thm 6.11, Cor. 6.6 with E_d): rank C E_d = rank E_d (= k_d), invariant zeros of
  (A, E_d, C, F_d) and their stability, (C, TA) detectable; warning when m = k_d (CT = 0: useless).
"""

from __future__ import annotations

import numpy as np

from fdi_cli.analysis.normal_ranks import shared_normal_rank
from fdi_cli.numerics.linalg import rank_info
from fdi_cli.numerics.parity import markov_toeplitz, observability_matrix, parity_space
from fdi_cli.numerics.stability import is_stable, unstable_mask
from fdi_cli.numerics.zeros import invariant_zeros, scale_realisation

#: largest parity matrix (rows) the parity test is run for
MAX_PARITY_ROWS = 600


def fault_input_matrices(plant, faults=None):
    """(E, F) of all faults: additive columns and, for multiplicative ones, the rewrite
    E = [dA dB], F = [dC dD] (f_M = θ [x; u])."""
    n, m, ku = plant.n, plant.m, plant.ku
    Es, Fs = [], []
    for f in plant.faults if faults is None else faults:
        if f.additive:
            e, fc = plant.fault_columns(f)
            Es.append(np.asarray(e, float))
            Fs.append(np.asarray(fc, float))
        else:
            dA = np.zeros((n, n)) if f.dA is None else np.asarray(f.dA, float).reshape(n, n)
            dB = np.zeros((n, ku)) if f.dB is None else np.asarray(f.dB, float).reshape(n, ku)
            dC = np.zeros((m, n)) if f.dC is None else np.asarray(f.dC, float).reshape(m, n)
            dD = np.zeros((m, ku)) if f.dD is None else np.asarray(f.dD, float).reshape(m, ku)
            Es.append(np.hstack([dA, dB]))
            Fs.append(np.hstack([dC, dD]))
    E = np.hstack(Es) if Es else np.zeros((n, 0))
    F = np.hstack(Fs) if Fs else np.zeros((m, 0))
    return E, F


def _relres(v, M):
    """max over columns of |v M|_c / (|v| |M|_c + 1e-8 ‖v‖∞ ‖M_c‖∞): an elementwise-scaled residual
    (columns of badly scaled parity matrices differ by decades), with a floor so that rounding-level
    entries of v meeting a large entry of M do not count as a violation."""
    if M.size == 0:
        return 0.0
    num = np.abs(v @ M)
    den = np.abs(v) @ np.abs(M) + 1e-8 * np.abs(v).max() * np.abs(M).max(axis=0)
    ok = den > 0
    return float(np.max(num[ok] / den[ok])) if ok.any() else 0.0


def _scaled_check(plant, v, s, E, F):
    """Residuals of v mapped to the scaled problem: v̂_i = v_i α^i / S, relative."""
    from fdi_cli.numerics.parity import _normalise_columns, scaled_parity_matrices

    blocks = [(plant.Ed, plant.Fd), (E, F)]
    Ho, (Hd, Hf), sc = scaled_parity_matrices(plant.A, plant.C, s, blocks)
    m = plant.m
    vh = np.array(v, dtype=float).copy()
    for i in range(s + 1):
        vh[i * m:(i + 1) * m] = vh[i * m:(i + 1) * m] * sc.alpha ** i / sc.out
    vh = vh / np.linalg.norm(vh)
    M = _normalise_columns(np.hstack([Ho, Hd]))
    Mf = _normalise_columns(Hf)
    return float(np.abs(vh @ M).max(initial=0.0)), float(np.abs(vh @ Mf).max(initial=0.0))


#: puidp per plant object and arguments (id → (weak reference, {arguments: result})): the check, the
#: applicability tests of the decoupling family and their designs ask it of one plant in one run
_PUIDP_ANSWERS: dict = {}


def puidp(plant, rtol=None, points=5, seed=0) -> dict:
    """Thm 6.1/6.2 (Rosenbrock) verdict for the whole fault set and per fault.

    Remembered for the plant object (plants are immutable) while it lives; each call gets its own copy.
    """
    import copy
    import weakref

    hit = _PUIDP_ANSWERS.get(id(plant))
    if hit is None or hit[0]() is not plant:
        hit = (weakref.ref(plant), {})
        _PUIDP_ANSWERS[id(plant)] = hit
        weakref.finalize(plant, _PUIDP_ANSWERS.pop, id(plant), None)
    key = (rtol, points, seed)
    if key not in hit[1]:
        hit[1][key] = _puidp(plant, rtol, points, seed)
    return copy.deepcopy(hit[1][key])


def _puidp(plant, rtol, points, seed) -> dict:
    A, C = plant.A, plant.C
    Ed, Fd = plant.Ed, plant.Fd
    E, F = fault_input_matrices(plant)
    kd = Ed.shape[1]
    nr_d = shared_normal_rank(A, Ed, C, Fd, rtol, points, seed) if kd else None
    rd = nr_d.rank if nr_d else 0
    out = {"rank_Gd": int(rd), "rosenbrock_d": int(plant.n + rd), "deciding_d": nr_d.to_dict() if nr_d else None}
    if E.shape[1] == 0:
        out.update({"solvable": False, "reason": "no faults"})
        return out
    nr_fd = shared_normal_rank(A, np.hstack([E, Ed]), C, np.hstack([F, Fd]), rtol, points, seed)
    out["rank_Gfd"] = int(nr_fd.rank)
    out["rosenbrock_fd"] = int(plant.n + nr_fd.rank)
    out["deciding_fd"] = nr_fd.to_dict()
    out["solvable"] = bool(nr_fd.rank > rd)
    per = {}
    for f in plant.faults:
        Ei, Fi = fault_input_matrices(plant, [f])
        if not np.any(Ei) and not np.any(Fi):
            per[f.name] = {"solvable": False, "rank": int(rd), "note": "fault enters nowhere"}
            continue
        r = shared_normal_rank(A, np.hstack([Ei, Ed]), C, np.hstack([Fi, Fd]), rtol, points, seed)
        per[f.name] = {"solvable": bool(r.rank > rd), "rank_Gfi_Gd": int(r.rank),
                       "kept_min": r.kept_min, "dropped_max": r.dropped_max}
    out["per_fault"] = per
    if rd >= plant.m:
        out["note"] = "rank G_d = m: no residual can be decoupled from d"
    return out


def _row_count(degrees, s: int) -> int:
    """D_s = Σ_{ν_i ≤ s} (s − ν_i + 1): the number of independent polynomial rows of degree ≤ s of a minimal
    basis with row degrees ν_i, i.e. the dimension of the parity space of order s."""
    return sum(s - nu + 1 for nu in degrees if nu <= s)


def parity_existence(plant, rtol=None) -> dict:
    """Algorithm 6.2 (the parity rank test (6.12), s = σ_min … ) answered from the system pencil.

    Ding 2008, Secs. 6.2/6.4: the parity vectors of order s decoupling d are the polynomial rows of degree
    ≤ s of the left nullspace of [A − λI, E_d; C, F_d] (Thm 6.4: the parity and the Rosenbrock test agree),
    so dim of the parity space = D_s(ν) for the left Kronecker indices ν of that pencil, and
    rank[H_o,s H_d,s] = (s+1)m − D_s(ν_d), rank[H_o,s H_d,s H_f,s] = (s+1)m − D_s(ν_df). (6.12) holds at
    order s iff D_s(ν_d) > D_s(ν_df). The indices come from the orthogonal staircase reductions of the
    nullspace core (:func:`fdi_cli.numerics.nullspace.nullspace_basis`), σ_min/σ_max/ρ from the
    observability staircase (:func:`fdi_cli.numerics.staircase.observability_staircase`): no parity
    matrix, no power of A. On plants small enough ((s+1)m ≤ ``MAX_PARITY_ROWS``, n ≤ 60) a parity vector
    of the minimum order is also built and verified (``verification``).

    Parameters
    ----------
    plant : Plant
        The plant (additive and multiplicative faults, Sec. 3.5 rewrite).
    rtol : float, optional
        Relative rank tolerance (default ``defaults["rank_rtol"]``).

    Returns
    -------
    dict
        ``sigma_min``, ``sigma_max``, ``rho``, ``bound_theorem_6_3``, ``search_bound``, ``orders`` (per s: the
        ranks and parity-space dimensions), ``min_order``, ``solvable``, ``route`` ("pencil"),
        ``left_indices_d``/``left_indices_fd``; ``verification`` on small plants.
    """
    from fdi_cli.numerics.nullspace import nullspace_basis
    from fdi_cli.numerics.staircase import observability_staircase

    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    Ed, Fd = plant.Ed, plant.Fd
    E, F = fault_input_matrices(plant)
    m = plant.m
    smin, smax, rho = observability_staircase(A, C, rtol)
    bound = smin + smax
    search = max(bound, plant.n)  # the left minimal indices of the pencil are at most n
    res = {"sigma_min": smin, "sigma_max": smax, "rho": rho, "bound_theorem_6_3": bound, "search_bound": search,
           "orders": [], "min_order": None, "route": "pencil"}
    if E.shape[1] == 0:
        res["solvable"] = False
        return res
    nu_d = nullspace_basis(A, B, C, D, Ed, Fd, rtol=rtol).degrees
    nu_df = nullspace_basis(A, B, C, D, np.hstack([Ed, E]), np.hstack([Fd, F]), rtol=rtol).degrees
    res.update({"left_indices_d": list(nu_d), "left_indices_fd": list(nu_df)})
    for s in range(smin, max(nu_d, default=0) + 1):
        dd, dfd = _row_count(nu_d, s), _row_count(nu_df, s)
        res["orders"].append({"s": s, "rank_fod": (s + 1) * m - dfd, "rank_od": (s + 1) * m - dd,
                              "parity_dim_d": dd, "parity_dim_fd": dfd, "solvable": dd > dfd})
        if dd > dfd:
            res["min_order"] = s
            break
    res["solvable"] = res["min_order"] is not None
    if res["solvable"] and res["min_order"] > bound:
        res["note"] = (f"minimum order {res['min_order']} exceeds the Thm 6.3 bound σ_min+σ_max = {bound} "
                       "(the bound assumes F_d = 0; with F_d ≠ 0 it can fail)")
    if res["solvable"] and (res["min_order"] + 1) * m <= MAX_PARITY_ROWS and plant.n <= 60:
        res["verification"] = _parity_verification(plant, res["min_order"], E, F, rtol)
    return res


def _parity_verification(plant, s, E, F, rtol) -> dict:
    """A parity vector of order s (Alg. 6.2) with v_s[H_o H_d] ≈ 0 and v_s H_f ≠ 0, residuals reported."""
    A, C, Ed, Fd = plant.A, plant.C, plant.Ed, plant.Fd
    V, _ = parity_space(A, C, s, Ed if Ed.shape[1] else None, Fd if Ed.shape[1] else None, rtol)
    if V.shape[0] == 0:
        return {"ok": False, "note": "no parity vector found"}
    Ho = observability_matrix(A, C, s)
    Hd = markov_toeplitz(A, Ed, C, Fd, s) if Ed.shape[1] else np.zeros((Ho.shape[0], 0))
    Hf = markov_toeplitz(A, E, C, F, s)
    # the combination of the basis with the largest fault response
    U, _, _ = np.linalg.svd(V @ Hf / np.maximum(np.abs(Hf).max(axis=0, keepdims=True), 1e-300))
    v = np.real(np.real_if_close(U[:, 0].conj() @ V))
    dres = max(_relres(v, Ho), _relres(v, Hd))
    fgain = _relres(v, Hf)
    sres, sgain = _scaled_check(plant, v, s, E, F)
    return {"parity_vector": [float(x) for x in v], "decoupling_residual": dres, "fault_gain": fgain,
            "scaled_decoupling_residual": sres, "scaled_fault_gain": sgain,
            "ok": bool(dres < 1e-6 and fgain > 1e-6 and sres < 1e-8 and sgain > 1e-6)}


def uio_conditions(plant, rtol=None) -> dict:
    """Conditions of Thm 6.11 / Cor. 6.6 (E_d) and the m = k_d warning."""
    rt = 1e-9 if rtol is None else rtol
    A, C, Ed, Fd = (np.asarray(x, float) for x in (plant.A, plant.C, plant.Ed, plant.Fd))
    n, m, kd = plant.n, plant.m, Ed.shape[1]
    out = {"k_d": kd, "m": m, "warnings": []}
    if kd == 0:
        out.update({"exists": True, "note": "no unknown inputs: an ordinary observer is a UIO"})
        return out
    sr = scale_realisation(A, Ed, C, Fd)
    rCE = rank_info(sr.C @ sr.B, rt)
    rE = rank_info(sr.B, rt)
    cond1 = rCE.rank == rE.rank == kd
    out["condition_I"] = {"rank_CEd": rCE.rank, "rank_Ed": rE.rank, "holds": bool(cond1),
                          "kept_min": rCE.kept_min, "dropped_max": rCE.dropped_max}
    if np.any(Fd):
        out["warnings"].append("F_d ≠ 0: the UIO of Thm 6.11 assumes y = Cx (d not in the output)")
    z = invariant_zeros(A, Ed, C, Fd)
    zstable = is_stable(z, plant.discrete, zeros=True)
    out["invariant_zeros"] = [[float(x.real), float(x.imag)] for x in z]
    out["zeros_stable"] = zstable
    cond2 = None
    if cond1:
        Mce = np.linalg.pinv(sr.C @ sr.B)
        TA = (np.eye(n) - sr.B @ Mce @ sr.C) @ sr.A
        ev = np.linalg.eigvals(TA)
        bad = []
        for lam in ev:
            unstable = bool(unstable_mask(lam * sr.alpha, plant.discrete))
            if unstable and rank_info(np.vstack([TA - lam * np.eye(n), sr.C]), 1e-7).rank < n:
                bad.append(complex(lam * sr.alpha))
        cond2 = not bad
        out["condition_II"] = {"holds": bool(cond2), "unobservable_unstable_modes_of_(C,TA)": [[b.real, b.imag] for b in bad]}
    if m == kd:
        out["warnings"].append("m = k_d: C T = 0, the UIO residual does not depend on the faults; use parity space / "
                               "UIDO (Alg. 6.12) instead")
    out["exists"] = bool(cond1 and cond2 and m > kd and not np.any(Fd))
    if not out["exists"]:
        out["alternatives"] = ["parity", "uido"]
    return out


__all__ = ["fault_input_matrices", "parity_existence", "puidp", "uio_conditions"]
