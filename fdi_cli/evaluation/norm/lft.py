"""The uncertain residual dynamics as a linear fractional transformation (LFT) for the norm-based
thresholds (Ding 2008, Secs. 9.2–9.3, eqs. 9.21–9.22 and 9.35)::

    x' = A x + Bw w + Bp φ          (x(k+1) = ... in discrete time)
    r  = C x + Dw w + Dp φ
    z  = Cz x + Dzw w,              φ = Δ z,   Δᵀ Δ ≤ I   (Δ may vary in time)

with w the bounded inputs (u and/or d). For the residual generator composed with the plant
(internal form, state x_r = [x; z_g]) and ``[ΔA ΔB ΔE_d; ΔC ΔD ΔF_d] = [E; F] Δ [G H J]``,
``σ̄(Δ) ≤ b`` this is Bp = [E; B_gy F], Dp = D_gy F, Cz = b [G 0], Dzw = b [H J] — the book's
Ē, D_p F, Ḡ, H̄ of (9.35), normalised by **multiplying** Ḡ, H̄ by the bound (corrected: the
"divide by √δ_Δ" of Algs 9.1/9.3/9.5 Step 0 is a typo; Ex. 9.1 reproduces only with multiplication).

* :class:`LFT`, :func:`nominal_lft`, :func:`sampled_lft` — the form, without uncertainty, and sampled (ZOH);
* :func:`uncertainty_lft`, :func:`polytopic_vertices` — built from the generator's internal form;
* :func:`reduce_lft`, :func:`minimal_lft`, :func:`reduce_vertices` — stable, balanced, minimal data for the LMIs
  of :mod:`fdi_cli.evaluation.norm.lmi_gains`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.balancing import balance, diagonal_scaling, gramian_balance
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.timedomain import TimeDomain


@dataclass(frozen=True)
class LFT:
    """Uncertain system in LFT form (see module docstring); ``ts`` None for continuous time."""

    A: np.ndarray
    Bw: np.ndarray
    Bp: np.ndarray
    C: np.ndarray
    Dw: np.ndarray
    Dp: np.ndarray
    Cz: np.ndarray
    Dzw: np.ndarray
    ts: float | None = None

    @property
    def n(self):
        return self.A.shape[0]

    @property
    def nw(self):
        return self.Bw.shape[1]

    @property
    def q(self):
        return self.Bp.shape[1]

    @property
    def p(self):
        return self.Cz.shape[0]

    @property
    def nr(self):
        return self.C.shape[0]

    @property
    def discrete(self):
        return self.ts is not None

    @property
    def domain(self) -> TimeDomain:
        """The time domain (stability, Lyapunov equation, sampling)."""
        return TimeDomain(self.ts)

    def nominal(self) -> SS:
        return SS(self.A, self.Bw, self.C, self.Dw, self.ts)

    def with_delta(self, Delta: np.ndarray) -> SS:
        """The system w → r for a constant Δ (q×p), by closing φ = Δ z."""
        A = self.A + self.Bp @ Delta @ self.Cz
        B = self.Bw + self.Bp @ Delta @ self.Dzw
        C = self.C + self.Dp @ Delta @ self.Cz
        D = self.Dw + self.Dp @ Delta @ self.Dzw
        return SS(A, B, C, D, self.ts)

    def columns(self, idx) -> LFT:
        return replace(self, Bw=self.Bw[:, idx], Dw=self.Dw[:, idx], Dzw=self.Dzw[:, idx])


def sampled_lft(lft: LFT, ts: float) -> LFT | None:
    """The LFT seen by a sampled evaluation of a continuous system: ZOH of the inputs, residual sampled.

    The simulation (and an on-line implementation) holds w over each sample and evaluates r(t_k) only,
    so the energy of the evaluation is Σ_k ‖r(t_k)‖² ts, **not** ∫‖r‖² dt: the continuous L2 gain does not
    bound it (sampling folds high-frequency energy; on the DC motor the d_meas channel has a sampled gain
    0.01351 against the continuous 0.01309). For held w and Δ constant over each sample, the map
    w_k → r(t_k) is exactly the discrete LFT (e^{A ts}, Γ Bw, Γ Bp, C, Dw, Dp, Cz = 0, Dzw),
    Γ = ∫_0^ts e^{A s} ds, **provided Cz = 0** (no uncertainty in A or C: then φ = Δ Dzw w is held too).
    With Cz ≠ 0, φ(t) = Δ Cz x(t) is not held and there is no exact discrete LFT: returns None.
    """
    from fdi_cli.model.plant import zoh

    if lft.discrete:
        return lft
    if lft.p and np.abs(lft.Cz).max(initial=0.0) > 0.0:
        return None
    nw = lft.nw
    Ad, Bd = zoh(lft.A, np.hstack([lft.Bw, lft.Bp]), float(ts))
    return LFT(Ad, Bd[:, :nw], Bd[:, nw:], lft.C, lft.Dw, lft.Dp, lft.Cz, lft.Dzw, float(ts))


def nominal_lft(sys: SS) -> LFT:
    n, nw, nr = sys.n, sys.n_inputs, sys.n_outputs
    return LFT(sys.A, sys.B, np.zeros((n, 0)), sys.C, sys.D, np.zeros((nr, 0)), np.zeros((0, n)),
               np.zeros((0, nw)), sys.ts)


def reduce_lft(lft: LFT) -> LFT:
    """Remove unstable modes that appear in no channel (e.g. cancelled plant integrators), balance."""
    from fdi_cli.numerics.norms import stable_part

    nw, q = lft.nw, lft.q
    big = SS(lft.A, np.hstack([lft.Bw, lft.Bp]), np.vstack([lft.C, lft.Cz]),
             np.block([[lft.Dw, lft.Dp], [lft.Dzw, np.zeros((lft.p, q))]]), lft.ts)
    st = stable_part(big, "norm-based threshold (the residual dynamics with the uncertainty channels)")
    A, B, C, D = st.A, st.B, st.C, st.D
    if A.size:
        A, B, C, _ = balance(A, B, C)
    if A.shape[0] == 0:  # static: one dummy decoupled stable state keeps every LMI well formed
        A = np.array([[0.5 if lft.discrete else -1.0]])
        B = np.zeros((1, B.shape[1]))
        C = np.zeros((C.shape[0], 1))
    nr = lft.nr
    out = LFT(A, B[:, :nw], B[:, nw:], C[:nr], D[:nr, :nw], D[:nr, nw:], C[nr:], D[nr:, :nw], lft.ts)
    # scale the φ channel (Δ is invariant under φ → sφ, z → z/s for scalar s)
    if q and lft.p:
        a = np.linalg.norm(np.vstack([out.Bp, out.Dp]))
        b = np.linalg.norm(np.hstack([out.Cz, out.Dzw]))
        if a > 0 and b > 0:
            s = math.sqrt(b / a)
            out = replace(out, Bp=out.Bp * s, Dp=out.Dp * s, Cz=out.Cz / s, Dzw=out.Dzw / s)
    return out


def minimal_lft(L: LFT) -> LFT:
    """Minimal realisation of [w φ] → [r z] (after :func:`reduce_lft`: every removed mode is stable, and a mode
    that is uncontrollable from [w φ] or unobservable from [r z] stays so when φ = Δ z is closed, so every
    closed-loop w → r is unchanged). Removes the non-minimal part that carries the generator's exact
    cancellation of u (R_u = 0 at Δ = 0), which otherwise makes the LMI ill conditioned. Kept as is when
    the reduction fails or removes nothing."""
    from fdi_cli.numerics.zeros import minimal_realisation

    if L.n <= 1:
        return L
    nw, q, nr = L.nw, L.q, L.nr
    B = np.hstack([L.Bw, L.Bp])
    C = np.vstack([L.C, L.Cz])
    D = np.block([[L.Dw, L.Dp], [L.Dzw, np.zeros((L.p, q))]])
    try:
        A, Bm, Cm, _ = minimal_realisation(L.A, B, C, D)
    except (ImportError, RuntimeError, ValueError, np.linalg.LinAlgError, NumericsError):  # slycot failed: keep it
        return L
    A, Bm, Cm = np.asarray(A, float), np.asarray(Bm, float), np.asarray(Cm, float)
    if A.shape[0] == 0 or A.shape[0] >= L.n:
        return L
    ev = np.linalg.eigvals(A)
    if not L.domain.is_stable(ev):
        return L
    A, Bm, Cm = gramian_balance(A, Bm, Cm, L.discrete)
    return LFT(A, Bm[:, :nw], Bm[:, nw:], Cm[:nr], L.Dw, L.Dp, Cm[nr:], L.Dzw, L.ts)


# ---- building the LFT from the generator's internal form ------------------------------------------

def uncertainty_lft(plant, generator: SS, uncertainty: dict, cols: str = "ud") -> LFT:
    """LFT of the residual dynamics (internal form, eqs. 9.21–9.22) with norm-bounded Δ (9.35).

    ``cols`` selects w: "u", "d" or "ud" (u then d). ``uncertainty`` is the spec's norm_bounded
    section (E, F, G, H, J, bound = σ̄(Δ) bound).
    """
    from fdi_cli.model.internal import internal_form, plant_in_domain

    if generator.discrete and not plant.discrete:
        raise NumericsError("norm-bounded uncertainty of a continuous plant with a sampled residual generator: "
                            "the uncertainty would have to be discretised (not supported); design a "
                            "continuous generator or give the plant in discrete time")
    form = internal_form(plant, generator)
    p = plant_in_domain(plant, generator)
    n, m, ku, kd = p.n, p.m, p.ku, p.kd
    E = np.asarray(uncertainty["E"], float).reshape(n, -1)
    q = E.shape[1]
    F = np.asarray(uncertainty.get("F") if uncertainty.get("F") is not None else np.zeros((m, q)), float).reshape(m, q)
    ref = next(uncertainty[k] for k in ("G", "H", "J") if uncertainty.get(k) is not None)
    j = np.asarray(ref).shape[0]
    G = _mat(uncertainty.get("G"), j, n)
    H = _mat(uncertainty.get("H"), j, ku)
    J = _mat(uncertainty.get("J"), j, kd)
    b = float(uncertainty["bound"])
    if uncertainty.get("bound_on") == "DtD":  # Δᵀ Δ ≤ δ I  ⇔  σ̄(Δ) ≤ √δ
        b = math.sqrt(b)
    ng = generator.n
    Bgy, Dgy = generator.B[:, ku:], generator.D[:, ku:]
    sys = form.system
    sl = {"u": form.slices["u"], "d": form.slices["d"]}
    idx = [c for key in cols for c in range(sl[key].start, sl[key].stop)]
    Bp = np.vstack([E, Bgy @ F])
    Dp = Dgy @ F
    Cz = b * np.hstack([G, np.zeros((j, ng))])
    Hfull = {"u": H, "d": J}
    Dzw = b * np.hstack([Hfull[key] for key in cols]) if cols else np.zeros((j, 0))
    return LFT(sys.A, sys.B[:, idx], Bp, sys.C, sys.D[:, idx], Dp, Cz, Dzw, sys.ts)


def polytopic_vertices(plant, generator: SS, uncertainty: dict, cols: str = "ud") -> list[SS]:
    """Residual dynamics w → r at every polytope vertex (each vertex plant composed with the generator)."""
    from dataclasses import replace as dc_replace

    from fdi_cli.model.internal import internal_form

    out = []
    for vert in uncertainty["vertices"]:
        kw = {}
        for key, attr in (("A", "A"), ("B", "B"), ("C", "C"), ("D", "D"), ("Ed", "Ed"), ("Fd", "Fd")):
            if vert.get(key) is not None:
                ref = getattr(plant, attr)
                kw[attr] = np.asarray(vert[key], float).reshape(ref.shape)
        pv = dc_replace(plant, **kw)
        form = internal_form(pv, generator)
        idx = [c for key in cols for c in range(form.slices[key].start, form.slices[key].stop)]
        out.append(form.system.columns(idx))
    return out


def _mat(M, r, c):
    if M is None:
        return np.zeros((r, c))
    return np.asarray(M, float).reshape(r, c)


def reduce_vertices(vertices):
    """Common balancing of all vertices (the vertex plants must be stable: x is in the state)."""
    for i, v in enumerate(vertices):
        if not v.is_stable():
            raise NumericsError(f"polytopic threshold: vertex {i + 1} residual dynamics are not stable "
                                f"(poles {np.array2string(v.poles(), precision=4)}); the LMIs of Thms 9.3–9.12 "
                                "need a plant that is stable at every vertex (use the closed loop)")
    t = diagonal_scaling(sum(np.abs(v.A) for v in vertices))
    return [SS(v.A * t[None, :] / t[:, None], v.B / t[:, None], v.C * t[None, :], v.D, v.ts) for v in vertices]


__all__ = ["LFT", "minimal_lft", "nominal_lft", "polytopic_vertices", "reduce_lft", "reduce_vertices", "sampled_lft",
           "uncertainty_lft"]
