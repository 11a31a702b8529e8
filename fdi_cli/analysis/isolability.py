"""Structural isolability (Ding 2008, Def. 4.6–4.8, Thm 4.2, Cor. 4.1–4.3, Thm 4.5).

* Group test (4.23): rank[G_ξ1 … G_ξl] = Σ rank G_ξi (normal ranks, block realisation).
* Additive faults (Cor. 4.2/4.3): isolable ⇔ normal rank of [A − pI, E; C, F] = n + l; the cheap
  necessary Claim l ≤ m is reported first.
* Pairwise matrix (4.22) and user groups (Example 4.2 strategy).
* Weak isolability for a constant input u0 (Thm 4.5): rank[G_θ1(p)u0 … G_θl(p)u0] = l; sampled u0
  cannot certify "for all constant u".
* Theorems 4.3/4.4 are FALSE as stated (a counterexample is in the tests): their Markov quantities are
  reported as labelled diagnostics only, never as a verdict.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.analysis.channels import ScaledPlant, colnorm
from fdi_cli.analysis.detectability import fault_realisation
from fdi_cli.analysis.normal_ranks import shared_normal_rank
from fdi_cli.numerics.linalg import rank_info
from fdi_cli.numerics.zeros import random_points


def stacked_realisation(plant, faults):
    """A realisation of [G_ξ1 … G_ξl] (Ding 2008, Sec. 4.3, eq. 4.23).

    Faults whose realisations (:func:`fault_realisation`) have the same A and C share one block of states (every
    additive fault and every θ_B/θ_D fault shares the plant's n states), the others get a block of their own
    (block-diagonal A); E places each fault's columns in its block's rows, C and F are concatenated. The transfer
    matrix is that of the fully block-diagonal stack, on l·n fewer states where the faults share A.
    """
    parts = [fault_realisation(plant, f) for f in faults]
    blocks: list[tuple[np.ndarray, np.ndarray, list[int]]] = []  # (A, C, indices of the faults in the block)
    for i, (Ai, _, Ci, _) in enumerate(parts):
        same = [b for b in blocks if b[0].shape == Ai.shape and b[1].shape == Ci.shape
                and np.array_equal(b[0], Ai) and np.array_equal(b[1], Ci)]
        if same:
            same[0][2].append(i)
        else:
            blocks.append((Ai, Ci, [i]))
    if len(blocks) == 1:
        A = blocks[0][0]
    else:
        from scipy.linalg import block_diag

        A = block_diag(*[b[0] for b in blocks])
    cols = np.cumsum([0] + [p[1].shape[1] for p in parts])
    E = np.zeros((A.shape[0], int(cols[-1])))
    row = 0
    for Ab, _, idx in blocks:
        for i in idx:
            E[row:row + Ab.shape[0], cols[i]:cols[i + 1]] = parts[i][1]
        row += Ab.shape[0]
    C = np.hstack([b[1] for b in blocks])
    F = np.hstack([p[3] for p in parts])
    return A, E, C, F


def _evaluations(sp: ScaledPlant, points: int, seed: int):
    """G_ξ(p̂_k) for every fault at shared random points (scaled): list over points of lists."""
    ev = []
    for p in random_points(points, seed + 101):
        H = sp.output_map(p)
        if H is None:
            continue
        X = sp.X(p) if any(ch.kind != "additive" for ch in sp.channels) else None  # additive Φ needs no X̂(p̂)
        ev.append([H @ sp.phi(ch, p, X) for ch in sp.channels])
    return ev


def _nrank(mats, rtol):
    best = None
    for Ms in mats:
        M = np.hstack(Ms) if Ms else np.zeros((0, 0))
        info = rank_info(colnorm(M), rtol) if M.size and np.any(M) else None
        r = info.rank if info else 0
        if best is None or r > best[0]:
            best = (r, info)
    return best if best else (0, None)


def isolability(plant, sp: ScaledPlant | None = None, groups=None, u0=None, rtol=None, points=5, seed=0) -> dict:
    """Isolability verdicts with deciding numbers (Thm 4.2, Cor. 4.1–4.3, Thm 4.5)."""
    rt = 1e-9 if rtol is None else rtol
    sp = sp or ScaledPlant(plant, rt)
    names = [f.name for f in plant.faults]
    l = len(names)
    res = {"claim_l_le_m": {"l": l, "m": plant.m, "holds": l <= plant.m,
                            "note": "necessary for additive faults (Claim before Cor. 4.3)"}}
    if l == 0:
        res.update({"isolable": True, "note": "no faults", "pairwise": [], "groups": {}})
        return res
    ev = _evaluations(sp, points, seed)
    single = [_nrank([[e[j]] for e in ev], rt)[0] for j in range(l)]
    total, info = _nrank(ev, rt)
    # Rosenbrock cross-check on the block realisation (raises NumericsError on disagreement)
    A, E, C, F = stacked_realisation(plant, plant.faults)
    nr = shared_normal_rank(A, E, C, F, rtol=rt, points=points, seed=seed)
    if nr.rank != total:
        from fdi_cli.errors import NumericsError

        raise NumericsError(f"isolability: normal rank of [G_ξ] by evaluation ({total}) and by the Rosenbrock "
                            f"matrix ({nr.rank}) disagree")
    res["isolable"] = bool(total == sum(single) and all(s >= 1 for s in single))
    res["rank_all"] = int(total)
    res["sum_of_ranks"] = int(sum(single))
    res["single_ranks"] = dict(zip(names, map(int, single)))
    res["deciding"] = nr.to_dict()
    if all(f.additive for f in plant.faults):
        # Cor. 4.3 is stated on the plant's system matrix [A − pI, E_f; C, F_f], whose normal rank is n + rank G_f
        # (A − pI is invertible at generic p); the block realisation above has l·n states and is not that matrix
        res["corollary_4_3"] = {"rosenbrock_rank": int(plant.n + total), "n_plus_l": int(plant.n + l),
                                "holds": bool(total == l)}
    pair = [[True] * l for _ in range(l)]
    for i in range(l):
        for j in range(i + 1, l):
            r = _nrank([[e[i], e[j]] for e in ev], rt)[0]
            ok = bool(r == single[i] + single[j] and single[i] >= 1 and single[j] >= 1)
            pair[i][j] = pair[j][i] = ok
        pair[i][i] = single[i] >= 1
    res["pairwise"] = pair
    res["non_isolable_pairs"] = [[names[i], names[j]] for i in range(l) for j in range(i + 1, l) if not pair[i][j]]
    gres = {}
    for g in groups or []:
        idx = [names.index(x) for x in g]
        r = _nrank([[e[j] for j in idx] for e in ev], rt)[0]
        s = sum(single[j] for j in idx)
        gres[",".join(g)] = {"isolable": bool(r == s and all(single[j] >= 1 for j in idx)), "rank": int(r), "sum_of_ranks": int(s)}
    res["groups"] = gres
    res["weak"] = weak_isolability(plant, sp, u0, rt, points, seed, evaluations=ev)
    res["markov_diagnostics"] = markov_diagnostics(plant, rt)
    return res


def weak_isolability(plant, sp, u0=None, rtol=1e-9, points=5, seed=0, evaluations=None) -> dict:
    """Thm 4.5: rank[G_ξ1(p)u0 … G_ξl(p)u0] = l (additive columns enter as they are).

    ``evaluations``: the G_ξ(p̂_k) of :func:`isolability` at the same points and seed, if already computed.
    """
    ev = _evaluations(sp, points, seed) if evaluations is None else evaluations
    l = len(plant.faults)
    ku = plant.ku

    def test(u):
        mats = []
        for e in ev:
            cols = []
            for f, G in zip(plant.faults, e):
                cols.append(G if f.additive else G @ u.reshape(ku, 1))
            mats.append(cols)
        r = _nrank(mats, rtol)[0]
        return bool(r == l), int(r)

    out = {"note": "Thm 4.5; 'generic' = all of 3 random constant inputs (sampled, cannot certify every u0)"}
    rng = np.random.default_rng(seed + 7)
    gen = [test(rng.standard_normal(ku))[0] for _ in range(3)] if ku else [False]
    out["generic"] = bool(all(gen))
    if u0 is not None:
        ok, r = test(np.asarray(u0, float))
        out["u0"] = [float(x) for x in np.ravel(u0)]
        out["for_u0"] = ok
        out["rank_for_u0"] = r
    return out


def _stack_ranks(Ms: np.ndarray, rtol: float) -> list[int]:
    """``rank_info(colnorm(M), rtol).rank`` of every matrix of the stack ``Ms`` (K × p × q; 0 for a zero matrix)
    from one batched SVD: nonzero columns scaled to unit norm, zero columns left zero (they add zero singular
    values only, never counted above rtol·σ_max)."""
    nc = np.linalg.norm(Ms, axis=1, keepdims=True)
    sv = np.linalg.svd(Ms / np.where(nc > 0, nc, 1.0), compute_uv=False)
    smax = sv[:, :1]
    return [int(r) for r in np.where(smax[:, 0] > 0, np.sum(sv > rtol * smax, axis=1), 0)]


def markov_diagnostics(plant, rtol=1e-9) -> dict:
    """(4.28)/(4.34) necessary condition and the Thm 4.3/4.4 quantities for the additive faults.

    Labelled: Theorems 4.3/4.4 are false as stated, so these are NOT verdicts.
    """
    add = [f for f in plant.faults if f.additive]
    l = len(add)
    if l == 0:
        return {"note": "no additive faults"}
    from fdi_cli.numerics.zeros import scale_realisation

    E = np.hstack([plant.fault_columns(f)[0] for f in add])
    F = np.hstack([plant.fault_columns(f)[1] for f in add])
    sr = scale_realisation(plant.A, E, plant.C, F)
    n = plant.n
    mk, X = [], sr.B  # C A^k B, k < n: A^k B by one product per step (not a matrix power per k)
    for _ in range(n):
        mk.append(sr.C @ X)
        X = sr.A @ X
    nec = rank_info(colnorm(np.vstack([sr.D] + mk)), rtol).rank if l else 0
    ranks = _stack_ranks(np.stack(mk), rtol) if mk else []
    return {
        "necessary_4_34": {"rank": int(nec), "l": l, "holds": nec == l,
                           "label": "necessary condition (4.28)/(4.34): rank [F; CE; ...; CA^{n-1}E] = l"},
        "theorem_4_3_quantities": {"m_ge_l": plant.m >= l, "full_rank_markov_indices": [j + 1 for j, r in enumerate(ranks) if r == l],
                                   "label": "Thm 4.3 is false as stated (its conditions can hold with G_yf rank deficient): "
                                            "heuristic, not a proof"},
    }


__all__ = ["isolability", "markov_diagnostics", "stacked_realisation", "weak_isolability"]
