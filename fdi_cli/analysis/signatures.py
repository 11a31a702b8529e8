"""Achievable fault signatures: the fault-subset scheme (Ding 2008, Sec. 13.1.2, Example 13.1).

For every subset S of faults decoupled together with d (the other faults' columns are treated as
unknown inputs, Sec. 13.1.2), a residual exists iff the normal rank of [G_yd G_yS] is < m (Thm 6.1),
and the generic residual of that family is sensitive to fault j ∉ S iff rank[G_yd G_yS G_yj] >
rank[G_yd G_yS]. The signature string has '0' for the faults whose transfer to that residual is
identically zero (S and every fault in the span) and '1' for the others.

*Weak*: the 1-faults have a nonzero transfer at a generic frequency. *Strong* at p0 (s = 0, z = 1 by
default): in addition every 1-fault has a nonzero gain at p0, i.e. w(p0) Φ_j(p0) ≠ 0 for the
polynomial left annihilators w(p) of the Rosenbrock pencil [A − pI, E_d, E_S; C, F_d, F_S]. Where the
pencil keeps its rank at p0 this is the left null space at p0; where it loses rank (a zero at p0)
the limit space is computed by :func:`~fdi_cli.analysis.channels.limit_left_null`.

Numerics: one scaled Rosenbrock SVD per evaluation point gives N0(p) (left null space of
[Â − p̂I, Ê_d; Ĉ, F̂_d]); every subset then needs only the SVD of the small matrix N0 Ψ̂_S, done in
one batched call. All decisions use one absolute tolerance on unit-norm columns and are reported
with their margins.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from fdi_cli.analysis.channels import ScaledPlant, colnorm, limit_left_null
from fdi_cli.errors import NumericsError
from fdi_cli.numerics.linalg import left_null_space
from fdi_cli.numerics.zeros import random_points
from fdi_cli.numfmt import sig

#: maximum number of faults for full subset enumeration (2^k subsets)
MAX_ENUM_FAULTS = 16


def _unit(M: np.ndarray) -> np.ndarray:
    if M.size == 0:
        return M
    nc = np.linalg.norm(M, axis=0)
    return M / np.where(nc > 0, nc, 1.0)


@dataclass
class _PointData:
    p: complex
    q: int  # dim of the left null space of P_d(p)
    Z: np.ndarray  # q × R   (decoupling columns, projected)
    Y: np.ndarray | None  # q × C (sensitivity columns, projected); None entries handled by valid mask
    yvalid: np.ndarray  # C bool: Φ evaluable at p
    N0: np.ndarray  # q × (n+m)
    rank_d: int  # rank P_d(p) - n


@dataclass
class SignatureResult:
    faults: tuple[str, ...]
    weak: list[str]
    strong: list[str]
    strong_by_frequency: dict
    subsets: list[dict]
    margins: dict
    rank_Gd: int
    residual_space_dim: int  # m - rank G_d
    enumerated: int
    truncated: bool
    notes: list[str] = field(default_factory=list)
    free_signature: str | None = None  # signature of S = {} (d decoupled only)

    def to_dict(self, max_subsets: int = 1024) -> dict:
        d = {
            "weak": self.weak, "strong": self.strong, "strong_by_frequency": self.strong_by_frequency,
            "rank_Gd": self.rank_Gd, "residual_space_dim": self.residual_space_dim,
            "enumerated_subsets": self.enumerated, "truncated": self.truncated,
            "margins": self.margins, "notes": self.notes, "d_only_signature": self.free_signature,
        }
        if len(self.subsets) <= max_subsets:
            d["subsets"] = self.subsets
        return d


class DecouplingEngine:
    """Generic and point-wise decoupling ranks for all fault subsets of a :class:`ScaledPlant`."""

    def __init__(self, sp: ScaledPlant, points: int = 5, seed: int = 0, tol: float | None = None):
        self.sp = sp
        self.tol = float(tol) if tol is not None else max(1e-8, 10 * sp.rtol)
        chans = sp.channels
        self.k = len(chans)
        # column groups
        self.dec_cols = [np.arange(0)] * self.k
        self.sen_cols = [np.arange(0)] * self.k
        r0 = c0 = 0
        dec, self._dec_groups, self._sen_groups = [], [], []
        for ch in chans:
            w = ch.decouple.shape[1]
            self._dec_groups.append(np.arange(r0, r0 + w))
            r0 += w
            dec.append(_unit(ch.decouple))
            c = 1 if ch.kind == "additive" else sp.ku
            self._sen_groups.append(np.arange(c0, c0 + c))
            c0 += c
        nm = sp.n + sp.m
        self.Psi = np.hstack(dec).astype(complex) if dec else np.zeros((nm, 0), complex)
        self.R, self.C = r0, c0
        self.dec_owner = np.concatenate([np.full(len(g), j) for j, g in enumerate(self._dec_groups)]) if r0 else np.zeros(0, int)
        self.sen_owner = np.concatenate([np.full(len(g), j) for j, g in enumerate(self._sen_groups)]) if c0 else np.zeros(0, int)
        pts = random_points(points, seed)
        data = [self._point(p) for p in pts]
        rmax = max(d.rank_d for d in data)
        self.generic = [d for d in data if d.rank_d == rmax]
        self.rank_d = rmax
        self.q = sp.m - rmax
        self.points = pts

    # ------------------------------------------------------------------------------------------
    def _phi_all(self, p: complex):
        sp = self.sp
        X = sp.X(p) if any(ch.kind != "additive" for ch in sp.channels) else None  # additive Φ needs no X̂(p̂)
        cols, valid = [], []
        for ch in sp.channels:
            ph = sp.phi(ch, p, X)
            w = 1 if ch.kind == "additive" else sp.ku
            if ph is None:
                cols.append(np.zeros((sp.n + sp.m, w), complex))
                valid.extend([False] * w)
            else:
                cols.append(_unit(ph))
                valid.extend([True] * w)
        Phi = np.hstack(cols) if cols else np.zeros((sp.n + sp.m, 0), complex)
        return Phi, np.array(valid, bool)

    def _point(self, p: complex) -> _PointData:
        sp = self.sp
        Pd = colnorm(sp.rosenbrock_d(p))
        N0 = left_null_space(Pd, sp.rtol) if Pd.size else np.eye(sp.n + sp.m, dtype=complex)
        r = sp.n + sp.m - N0.shape[0]  # the rank decided by the same SVD as the left null space
        Phi, valid = self._phi_all(p)
        return _PointData(p, N0.shape[0], N0 @ self.Psi, N0 @ Phi, valid, N0, r - sp.n)

    # ------------------------------------------------------------------------------------------
    def _batch(self, pd: _PointData, masks: np.ndarray):
        """Ranks of N0 Ψ_S and sensitivities for boolean subset masks (Nsub × k)."""
        nsub = masks.shape[0]
        q = pd.q
        if q == 0:
            # no residual space: nothing kept (inf, as below without decoupled columns), nothing dropped
            return (np.zeros(nsub, int), np.zeros((nsub, self.k)), np.full(nsub, np.inf), np.zeros(nsub))
        colmask = masks[:, self.dec_owner] if self.R else np.zeros((nsub, 0), bool)
        if self.R:
            Zs = pd.Z[None, :, :] * colmask[:, None, :]
            U, sv, _ = np.linalg.svd(Zs, full_matrices=True)
            ranks = np.sum(sv > self.tol, axis=1)
            kept = np.where(ranks > 0, np.take_along_axis(sv, np.clip(ranks - 1, 0, None)[:, None], 1)[:, 0], np.inf)
            dropped = np.where(ranks < sv.shape[1], np.take_along_axis(sv, np.clip(ranks, 0, sv.shape[1] - 1)[:, None], 1)[:, 0], 0.0)
        else:
            U = np.broadcast_to(np.eye(q, dtype=complex), (nsub, q, q))
            ranks = np.zeros(nsub, int)
            kept, dropped = np.full(nsub, np.inf), np.zeros(nsub)
        # projection of Y onto the left null space of Z_S: rows of U^H beyond the rank
        proj = np.conj(np.swapaxes(U, 1, 2)) @ pd.Y[None, :, :] if self.C else np.zeros((nsub, q, 0))
        rowmask = np.arange(q)[None, :] >= ranks[:, None]
        proj = proj * rowmask[:, :, None]
        cn = np.linalg.norm(proj, axis=1)  # nsub × C
        cn = cn * pd.yvalid[None, :]
        sens = np.zeros((nsub, self.k))
        for j, g in enumerate(self._sen_groups):
            if g.size:
                sens[:, j] = cn[:, g].max(axis=1)
        return ranks, sens, kept, dropped

    def generic_eval(self, masks: np.ndarray):
        """Generic (max over points) subset ranks and sensitivities."""
        best_rank = None
        per = []
        for pd in self.generic:
            per.append(self._batch(pd, masks))
        ranks = np.max(np.stack([r[0] for r in per]), axis=0)
        sens = np.zeros((masks.shape[0], self.k))
        kept = np.full(masks.shape[0], np.inf)
        dropped = np.zeros(masks.shape[0])
        for (rk, sn, kp, dr) in per:
            ok = rk == ranks
            sens = np.where(ok[:, None], np.maximum(sens, sn), sens)
            kept = np.where(ok, np.minimum(kept, kp), kept)
            dropped = np.where(ok, np.maximum(dropped, dr), dropped)
        del best_rank
        return ranks, sens, kept, dropped

    def strong_eval(self, p0: complex, masks: np.ndarray, generic_ranks: np.ndarray):
        """Sensitivities at the scaled point p0 (limit spaces where the pencil drops rank)."""
        sp = self.sp
        pd = self._point(p0)
        nsub = masks.shape[0]
        sens = np.zeros((nsub, self.k))
        notes = []
        chain = np.zeros(nsub, bool)
        if pd.rank_d == self.rank_d:
            rk, sn, _, _ = self._batch(pd, masks)
            same = rk == generic_ranks
            sens[same] = sn[same]
            chain = ~same
        else:
            chain[:] = True
        chain &= (self.q - generic_ranks) > 0
        if chain.any():
            notes.append(f"p0 = {p0 * sp.alpha:.4g} is a zero of the Rosenbrock pencil for {int(chain.sum())} subset(s): "
                         "limit null spaces of the polynomial annihilators used")
            Phi, valid = self._phi_all(p0)
            n = sp.n
            for i in np.nonzero(chain)[0]:
                S = np.nonzero(masks[i])[0]
                cols = [sp.rosenbrock_d(p0)] + [self.Psi[:, self._dec_groups[j]] for j in S]
                P0 = np.hstack(cols)
                J = np.zeros_like(P0)
                J[:n, :n] = np.eye(n)
                sc = np.linalg.norm(np.vstack([P0, J]), axis=0)
                sc = np.where(sc > 0, sc, 1.0)
                target = int(self.q - generic_ranks[i])
                W, _ = limit_left_null(P0 / sc, J / sc, target, sp.rtol, n + 1)
                cn = np.linalg.norm(W @ Phi, axis=0) * valid
                for j, g in enumerate(self._sen_groups):
                    if g.size:
                        sens[i, j] = cn[g].max()
        if not pd.yvalid.all():
            bad = sorted({sp.channels[self.sen_owner[c]].name for c in np.nonzero(~pd.yvalid)[0]})
            notes.append(f"{', '.join(bad)}: nominal state has no steady state at p0 = {p0 * sp.alpha:.4g} (pole); "
                         "gain not evaluable, counted as zero")
        return sens, notes


def _p0_list(sp: ScaledPlant, frequencies):
    """Scaled evaluation points for the strong signatures: DC (s = 0 / z = 1) or the given ω."""
    domain = sp.plant.time_domain
    if frequencies is None:
        return [("dc", complex(domain.boundary_points(0.0)))]
    return [(f"{float(w):g}", complex(domain.boundary_points(float(w)))) for w in frequencies]


def fault_signatures(sp: ScaledPlant, frequencies=None, points: int = 5, seed: int = 0,
                     engine: DecouplingEngine | None = None) -> SignatureResult:
    """Achievable weak and strong fault signatures (Ding 2008, Sec. 13.1.2).

    Parameters
    ----------
    sp : ScaledPlant
    frequencies : sequence of float, optional
        ω [rad/s] for the strong signatures (default DC: s = 0, or z = 1 if discrete). With several,
        a signature is strong when it is strong at every given frequency.
    """
    eng = engine or DecouplingEngine(sp, points, seed)
    k = eng.k
    names = tuple(ch.name for ch in sp.channels)
    notes = []
    if k == 0:
        return SignatureResult(names, [], [], {}, [], {}, eng.rank_d, eng.q, 0, False,
                               ["no faults declared"], None)
    truncated = k > MAX_ENUM_FAULTS
    if not truncated:
        masks = ((np.arange(2 ** k)[:, None] >> np.arange(k)[None, :]) & 1).astype(bool)
    else:
        maxsize = max(eng.q - 1, 0)
        subs = [c for r in range(0, maxsize + 1) for c in itertools.combinations(range(k), r)]
        masks = np.zeros((len(subs), k), bool)
        for i, c in enumerate(subs):
            masks[i, list(c)] = True
        notes.append(f"{k} faults: only subsets of size <= {maxsize} enumerated")
    ranks, sens, kept, dropped = eng.generic_eval(masks)
    exists = (eng.q - ranks) > 0
    bits = (sens > eng.tol) & ~masks & exists[:, None]
    # strong
    p0s = _p0_list(sp, frequencies)
    strong_ok = np.ones(masks.shape[0], bool)
    strong_by = {}
    ssens_all = []
    for label, p in p0s:
        ssens, nts = eng.strong_eval(p / sp.alpha, masks, ranks)
        notes.extend(nts)
        ssens_all.append(ssens)
        ok = np.all(~bits | (ssens > eng.tol), axis=1) & exists
        strong_by[label] = ok
        strong_ok &= ok

    def sigstr(b):
        return "".join("1" if x else "0" for x in b)

    weak, strong, subsets = set(), set(), []
    by_freq = {lab: set() for lab in strong_by}
    for i in range(masks.shape[0]):
        s = sigstr(bits[i])
        if exists[i] and "1" in s:
            weak.add(s)
            if strong_ok[i]:
                strong.add(s)
            for lab, ok in strong_by.items():
                if ok[i]:
                    by_freq[lab].add(s)
        subsets.append({
            "decoupled": [names[j] for j in range(k) if masks[i, j]],
            "residual_exists": bool(exists[i]),
            "residual_dim": int(max(eng.q - ranks[i], 0)),
            "signature": s if exists[i] else None,
            "strong": bool(strong_ok[i]) if exists[i] and "1" in s else False,
        })
    # margins of all decisions
    sens_gen = sens[~masks & exists[:, None]]
    nz = sens_gen[sens_gen > eng.tol]
    zz = sens_gen[sens_gen <= eng.tol]
    kept_f = kept[np.isfinite(kept)]
    margins = {
        "tol": eng.tol,
        "subset_rank": {"kept_min": float(kept_f.min()) if kept_f.size else None,
                        "dropped_max": float(dropped.max()) if dropped.size else None},
        "sensitivity": {"nonzero_min": float(nz.min()) if nz.size else None,
                        "zero_max": float(zz.max()) if zz.size else None},
    }
    close = [f"{what} {sig(v)}" for what, v in (
        ("the smallest nonzero fault sensitivity of a decoupled residual", margins["sensitivity"]["nonzero_min"]),
        ("the smallest singular value kept by a subset rank test", margins["subset_rank"]["kept_min"]))
        if v is not None and v < 1e3 * eng.tol]
    if close:
        notes.append(f"small decision margin: {' and '.join(close)} within 3 decades of the tolerance {sig(eng.tol)}: "
                     "the achievable signatures are near the rank threshold")
    free = sigstr(bits[0]) if exists[0] else None
    return SignatureResult(names, sorted(weak), sorted(strong), {lab: sorted(v) for lab, v in by_freq.items()},
                           subsets, margins, eng.rank_d, eng.q, int(masks.shape[0]), truncated, notes, free)


__all__ = ["DecouplingEngine", "SignatureResult", "fault_signatures", "MAX_ENUM_FAULTS"]
del NumericsError
