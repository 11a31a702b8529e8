"""Residual generators robust against model uncertainty (Ding 2008, Ch. 8, Secs. 8.2–8.4).

Methods:

* ``refmodel-polytopic`` — Alg. 8.2 (CT, (8.37)–(8.39)) and its DT version (8.40)–(8.43) corrected
  (N38 = [C_refᵀ; −C_iᵀVᵀ]; the book prints the opposite sign of the second block): the FDF (L, V) minimising the L2 gain from
  d̄ = [u; d; f] to r_ref − r over every plant of the polytope, where r_ref is the unified-solution
  FDF of the nominal plant (reference model (8.21), Zhong et al.). P = blkdiag(P_xx, P33), Y = P33 L.
* ``refmodel-normbounded`` — Thm 8.1 / Alg. 8.1 (CT (8.29), linearised to a 7×7 block LMI) and the DT analogue of Remark 8.4 (BRL of Lemma 7.9 + Lemma 8.1, as Thm 9.2).
* ``uncertainty-as-disturbance`` — Sec. 8.2, (8.17)–(8.18): φ = Δ[G H J][x; u; d] treated as an
  extra unknown input, E_d̃ = [E, E_d], F_d̃ = [F, F_d], and any Ch. 7 method (default ``unified``)
  applied to the extended plant.

``hminus-hinf-polytopic`` (Sec. 8.4.2) lives in :mod:`fdi_cli.design.robust.hminus_polytopic` and reuses the
helpers here.

All SDPs are solved once for the optimal γ (no bisection, γ enters linearly), with a diagonal state
scaling (on by default), and re-verified numerically (:mod:`fdi_cli.numerics.lmi`). Every design
then certifies, **independently of the design LMI**, the robust d → r gain of the exported
generator over the declared uncertainty (``checks["certified_gamma_dr"]``, Lemma 8.2 / Lemma 8.1
with a full P, :func:`fdi_cli.analysis.robust.generator_hinf_bound`).

The uncertainty is read from ``plant.meta["uncertainty"]`` (a :mod:`fdi_cli.model.uncertainty`
object, or the spec dict).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import reference_model
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError, SpecError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.lmi import IPM, interior_point
from fdi_cli.numerics.stability import is_stable
from fdi_cli.spec.schema import AnyValue, Bool, Dict, F, Map, Num, Str

SOLVER_CHOICES = ["auto", "IPM", "CLARABEL", "SCS"]

#: default wall-clock budget [s] of the reference-model refinement (option ``time_limit``)
TIME_LIMIT = 60.0
#: default ``refine`` (common-P rounds) and ``vertex_rounds`` (rounds at the piecewise certificates): at most this many
#: analysis/synthesis rounds; a round that lowers the certified γ by less than the refine_rtol tolerance (relative) ends them.
#: Measured on six seeded random polytopic plants (n = 2–8; ratio γ_ref / unified worst-vertex gain): 2 + 5 rounds
#: sum to 4.283, 2 + 2 to 4.372, 5 + 5 to 4.320 (5 common rounds can lead the vertex rounds to a worse local optimum:
#: 0.647 against 0.565 on one plant); 10 rounds gained < 0.5 % more
REFINE_ROUNDS = 2
VERTEX_ROUNDS = 5

COMMON_OPTIONS = {
    "V": F(Str("post-filter V: free (an LMI variable), opt (V_opt of the reference model) or identity",
               enum=["free", "opt", "identity"]), default="free"),
    "L_bound": F(Num("norm cap κ: ‖L‖₂ ≤ κ (P33 ⪰ μI, [[P33, Y], [Yᵀ, κ²μI]] ⪰ 0); robust designs tend to "
                     "large ‖L‖", exclusive_minimum=0)),
    "scale_states": F(Bool("state coordinates of the LMIs: diagonal balancing, then the Lyapunov coordinates of the "
                           "(centre) plant, numerics.lmi.lmi_coordinates; undone on L"), default=True),
    "solver": F(Str("SDP solver: IPM (the Schur-complement interior-point method of fdi_cli.numerics.sdp), CLARABEL or "
                    "SCS; auto: IPM, then Clarabel, then SCS (the refinement steps: IPM, then Clarabel)",
                    enum=SOLVER_CHOICES), default="auto"),
    "lmi_tol": F(Num("strictness margin of the LMIs, relative to the data scale", exclusive_minimum=0),
                 default=1e-8),
    "reference": F(Str("reference model: unified (Thm 7.16/7.18) or unified_general (Sec. 7.11, regularised); "
                       "auto: unified when it applies", enum=["auto", "unified", "unified_general"]), default="auto"),
    "delta": F(Num("δ of unified_general when it is the reference", exclusive_minimum=0), default=0.01),
    "refine": F(Num("at most this many rounds of full-P analysis / fixed-P synthesis after the book's block-diagonal "
                    f"LMI (0: off); a round that lowers γ by less than {defaults['refine_rtol']:.1%} ends them", minimum=0, integer=True),
                default=REFINE_ROUNDS),
    "time_limit": F(Num("wall-clock budget in seconds of the refinement and of the d → r re-certification after it: "
                        "once it is spent, no further round, start or piece is begun (an SDP under way is finished), "
                        "the best certified design is returned and the d → r certificate keeps its valid, looser "
                        "piece bounds",
                        exclusive_minimum=0), default=TIME_LIMIT),
}


def _solvers(opts) -> tuple:
    s = opts.get("solver", "auto")
    return (IPM, "CLARABEL", "SCS") if s in (None, "auto") else (s,)


# ---------------------------------------------------------------------------------------------
# uncertainty access and applicability
# ---------------------------------------------------------------------------------------------
def plant_uncertainty(plant):
    from fdi_cli.model.uncertainty import get_uncertainty

    return get_uncertainty(plant)


def _kind_defect(plant, kinds: tuple[str, ...]) -> str | None:
    try:
        unc = plant_uncertainty(plant)
    except SpecError as exc:  # an invalid declaration is a reason, not a crash
        return f"the declared uncertainty is invalid: {exc}"
    if unc is None:
        return ("no model uncertainty is declared (plant.meta['uncertainty'] / spec key uncertainty: "
                f"{' or '.join(kinds)})")
    kind = "polytopic" if unc.kind == "parametric" else unc.kind
    if kind == "multimodel":
        from fdi_cli.model.uncertainty import MULTIMODEL_REFUSAL

        return MULTIMODEL_REFUSAL
    if kind not in kinds:
        return f"the declared uncertainty is {unc.kind}; this method needs {' or '.join(kinds)}"
    if plant.m == 0:
        return "the plant has no outputs"
    return None


def loop_matrix(pv) -> np.ndarray:
    """The state matrix of the loop the spec declares at the plant ``pv``: A (open loop) or the closed loop of
    plant and controller (Ding 2008, Sec. 3.6), per vertex."""
    from fdi_cli.model.loop import close_loop, controller_of

    K = controller_of(pv)
    return pv.A if K is None else close_loop(pv, K)[0].A


def _abscissa(A, discrete: bool) -> tuple[float, bool]:
    """(spectral radius or abscissa of A, whether A is unstable by the one stability predicate)."""
    e = np.linalg.eigvals(A)
    v = float(np.max(np.abs(e), initial=0.0)) if discrete else float(np.max(e.real, initial=-np.inf))
    return v, not is_stable(e, discrete)


def _stability_defect(plant, unc) -> str | None:
    """The loop must be stable at the nominal plant and at every vertex (or sampled boundary Δ): the plant state
    is part of every robust LMI of Ch. 8. In closed loop the loop is closed per vertex (Sec. 3.6)."""
    from fdi_cli.model.loop import controller_of
    from fdi_cli.model.uncertainty import NormBounded, as_polytope

    closed = controller_of(plant) is not None
    what = "spectral radius" if plant.discrete else "spectral abscissa"

    v0, bad = _abscissa(loop_matrix(plant), plant.discrete)
    if bad:
        if closed:
            return (f"the declared closed loop (plant + controller) is not asymptotically stable at the nominal plant "
                    f"({what} {v0:.4g}): the controller does not stabilise it")
        return (f"the nominal plant is not asymptotically stable ({what} {v0:.4g}; the plant state enters the robust "
                "LMIs): declare the stabilising controller (spec key controller) and the design works on the loop")
    loop = "closed loop" if closed else "plant"
    poly = as_polytope(unc, plant)
    if poly is not None:
        for i, pv in enumerate(poly.vertex_plants(plant)):
            v, bad = _abscissa(loop_matrix(pv), plant.discrete)
            if bad:
                return (f"the {loop} at vertex {i} of the polytope is unstable ({what} {v:.4g}); Alg. 8.2 needs every "
                        f"vertex {loop} stable: shrink the polytope{'' if closed else ' or close the loop (controller)'}")
    if isinstance(unc, NormBounded):
        rng = np.random.default_rng(12345)
        for D in unc.sample_deltas(16, rng, boundary_fraction=1.0):
            v, bad = _abscissa(loop_matrix(unc.perturbed(plant, D)), plant.discrete)
            if bad:
                return (f"the {loop} is not robustly stable: a Δ with σ_max(Δ) = {unc.bound:g} gives {what} {v:.4g}; "
                        "reduce bound")
    return None


def _reference_defect(plant) -> str | None:
    from fdi_cli.design.observer_parity.fdf import detectability_defect

    if plant.kf == 0 and plant.kd == 0:
        return "the plant has neither unknown inputs nor faults"
    return detectability_defect(plant.A, plant.C, plant.discrete)


# ---------------------------------------------------------------------------------------------
# the augmented reference-model error system (8.26)–(8.27), affine in (L, V)
# ---------------------------------------------------------------------------------------------
def open_loop_blocks(pl, dlt=None) -> dict:
    """:func:`fdi_cli.model.loop.loop_vertex` of the open loop at the vertex nominal + ``dlt`` (the book's deltas
    of (8.5); None: the nominal plant), without forming the vertex plant."""
    n, m, ku, kd, kf = pl.n, pl.m, pl.ku, pl.kd, pl.kf
    d = dlt or {"A": np.zeros((n, n)), "B": np.zeros((n, ku)), "C": np.zeros((m, n)), "D": np.zeros((m, ku)),
                "Ed": np.zeros((n, kd)), "Fd": np.zeros((m, kd))}
    return {"A": pl.A + d["A"], "B": np.hstack([pl.B + d["B"], pl.Ed + d["Ed"], pl.Ef]), "X": np.eye(n),
            "Ux": np.zeros((ku, n)), "Ue": np.eye(ku, ku + kd + kf),
            "Ax": d["A"], "Be": np.hstack([d["B"], pl.Ed + d["Ed"], pl.Ef]),
            "Cx": d["C"], "De": np.hstack([d["D"], pl.Fd + d["Fd"], pl.Ff])}


def loop_blocks(pl, dlt=None, controller=None) -> dict:
    """The loop blocks (:func:`fdi_cli.model.loop.loop_vertex`) of the vertex nominal + ``dlt`` in the loop the
    spec declares: the plant alone, or closed by ``controller`` (Ding 2008, Sec. 3.6, per vertex)."""
    if controller is None:
        return open_loop_blocks(pl, dlt)
    from fdi_cli.model.loop import loop_vertex

    pv = pl if dlt is None else replace(pl, **{k: getattr(pl, k) + dlt[k] for k in dlt})
    return loop_vertex(pv, pl, controller)


class RefModelData:
    """Data of x_o = [x_ref; x_l; e], d̄ = [u; d; f] (closed loop: [w; d; f]), output r_ref − r, at one vertex.

    x_l is the loop state (:func:`fdi_cli.model.loop.loop_vertex`: the plant state in open loop, plant and
    controller states in closed loop, Sec. 3.6). State rows of A_o, B_o: ``[Axx; Ae0 − L Ae1]``,
    ``[Bxx; Be0 − L Be1]``; output ``C_o = Cc0 − V Cc1``, ``D_o = Dc0 − V Dc1`` ((8.26)–(8.27) with the vertex
    deltas of Alg. 8.2; the sign of the V·C_i block of N38 corrected to −C_iᵀVᵀ, as r = V(y − ŷ) requires).
    ``dlt`` (open loop) or ``loop`` (the blocks of :func:`loop_blocks`) give the vertex.

    ``tracking``: :meth:`system` and the blocks ``A0, B0, Le, A1, B1, C0, C1`` (A_o = A0 − Le L A1, …) are in the
    coordinates [x_ref − e; x_l; e]. Near the reference model (L ≈ L_opt, V ≈ V_opt, a small uncertainty) x_ref
    and e nearly cancel in r_ref − r, so a Lyapunov matrix of the book's coordinates is nearly singular
    (P ≈ [[p, −p], [−p, p]]) and the solvers stop inaccurate; in the tracking coordinates the same certificate is
    well conditioned (a similarity: γ is unchanged). :meth:`products` (the book's block-diagonal P, Y = P33 L)
    stays in the book's coordinates.
    """

    def __init__(self, pl, Lopt, Vopt, dlt=None, loop=None, tracking=False):
        n, m, kd, kf = pl.n, pl.m, pl.kd, pl.kf
        lv = open_loop_blocks(pl, dlt) if loop is None else loop
        A, C, Ed, Fd, Ef, Ff = pl.A, pl.C, pl.Ed, pl.Fd, pl.Ef, pl.Ff
        Aref = A - Lopt @ C
        Edr, Efr = Ed - Lopt @ Fd, Ef - Lopt @ Ff
        O = np.zeros
        nl, k = lv["A"].shape[0], lv["B"].shape[1]
        kr = k - kd - kf
        self.n, self.nl, self.k, self.loop = n, nl, k, lv
        self.Axx = np.block([[Aref, O((n, nl)), O((n, n))], [O((nl, n)), lv["A"], O((nl, n))]])
        self.Bxx = np.vstack([np.hstack([O((n, kr)), Edr, Efr]), lv["B"]])
        self.Ae0 = np.hstack([O((n, n)), lv["Ax"], A])
        self.Ae1 = np.hstack([O((m, n)), lv["Cx"], C])
        self.Be0 = lv["Be"]
        self.Be1 = lv["De"]
        self.Cc0 = np.hstack([Vopt @ C, O((Vopt.shape[0], nl + n))])
        self.Cc1 = self.Ae1
        self.Dc0 = np.hstack([O((Vopt.shape[0], kr)), Vopt @ Fd, Vopt @ Ff])
        self.Dc1 = self.Be1
        no = 2 * n + nl
        S, Si = np.eye(no), np.eye(no)
        if tracking:
            S[:n, n + nl:], Si[:n, n + nl:] = -np.eye(n), np.eye(n)
        self.tracking = tracking
        self.S = S
        self.A0 = S @ np.vstack([self.Axx, self.Ae0]) @ Si
        self.Le = S @ np.vstack([O((n + nl, n)), np.eye(n)])
        self.A1 = self.Ae1 @ Si
        self.B0 = S @ np.vstack([self.Bxx, self.Be0])
        self.B1 = self.Be1
        self.C0 = self.Cc0 @ Si
        self.C1 = self.Cc1 @ Si

    @property
    def order(self) -> int:
        """States of the error system x_o = [x_ref; x_l; e]."""
        return 2 * self.n + self.nl

    def system(self, L, V, ts=None):
        from fdi_cli.numerics.statespace import SS

        A = self.A0 - self.Le @ L @ self.A1
        B = self.B0 - self.Le @ L @ self.B1
        return SS(A, B, self.C0 - V @ self.C1, self.Dc0 - V @ self.Dc1, ts)

    def products(self, Pxx, P33, Y, V):
        """(P A_o, P B_o, C_o, D_o) with P = blkdiag(P_xx, P33) and Y = P33 L (linear in the variables)."""
        from fdi_cli.analysis.robust import bmat

        PA = bmat([[Pxx @ self.Axx], [P33 @ self.Ae0 - Y @ self.Ae1]])
        PB = bmat([[Pxx @ self.Bxx], [P33 @ self.Be0 - Y @ self.Be1]])
        return PA, PB, self.Cc0 - V @ self.Cc1, self.Dc0 - V @ self.Dc1


def _scaled(plant, T, Ti):
    """Plant in the coordinates x = T x̃ (Ti = T⁻¹)."""
    return replace(plant, A=Ti @ plant.A @ T, B=Ti @ plant.B, C=plant.C @ T, Ed=Ti @ plant.Ed, Ef=Ti @ plant.Ef,
                   meta={})


def _scaled_delta(d, T, Ti):
    return {"A": Ti @ d["A"] @ T, "B": Ti @ d["B"], "C": d["C"] @ T, "D": d["D"], "Ed": Ti @ d["Ed"], "Fd": d["Fd"]}


def lmi_state_coordinates(plant, opts, vertex_deltas=None, magnitude=None) -> tuple[np.ndarray, np.ndarray]:
    """(T, T⁻¹) of the LMIs of the Ch. 8 designs: :func:`fdi_cli.numerics.lmi.lmi_coordinates` of the vertex
    matrices A + ΔA_i (balancing, then the Lyapunov coordinates of their centre), or I with
    ``scale_states: false``. L found in these coordinates is T L̃ in the original ones."""
    from fdi_cli.numerics.lmi import lmi_coordinates

    if not opts.get("scale_states", True):
        return np.eye(plant.n), np.eye(plant.n)
    As = [plant.A + d["A"] for d in vertex_deltas] if vertex_deltas else [plant.A]
    T = lmi_coordinates(As, plant.discrete, magnitude)
    return T, np.linalg.inv(T)


def _fixed_V(opts, Vopt, m):
    choice = opts.get("V", "free")
    if choice == "opt":
        return Vopt
    if choice == "identity":
        return np.eye(m)
    return None


def refmodel_context(plant, Lopt, Vopt, opts, vertex_deltas=None, nb=None, deadline=None):
    """Scaled data of the reference-model LMIs (used by the designs and by bench/lmi_uncertain.py); ``deadline``
    (time.monotonic) ends the refinement, by default ``time_limit`` seconds from now."""
    from fdi_cli.model.loop import controller_of

    mag = None if nb is None else np.abs(nb.E) @ np.ones((nb.q, nb.p)) @ np.abs(nb.Gs)

    T, Ti = lmi_state_coordinates(plant, opts, vertex_deltas, mag)
    ps = _scaled(plant, T, Ti)
    K = controller_of(plant)
    Lo = Ti @ Lopt
    deltas = [None] if vertex_deltas is None else [_scaled_delta(d, T, Ti) for d in vertex_deltas]
    tracking = nb is None
    data = [RefModelData(ps, Lo, Vopt, loop=loop_blocks(ps, d, K), tracking=tracking) for d in deltas]
    nbs = None
    if nb is not None:
        nbs = {"E": Ti @ nb.E, "F": nb.F, "q": nb.q, "p": nb.p,
               **_nb_blocks(ps, Ti @ nb.E, nb.F, nb.Gs @ T, nb.Hs, nb.Js, K)}
    sc = max(float(np.max(np.abs(M))) for dd in data for M in (dd.Axx, dd.Bxx, dd.Ae0, dd.Be0, dd.Cc0, dd.Dc1)
             if M.size)
    ctx = {"plant": ps, "data": data, "nb": nbs, "mg": float(opts.get("lmi_tol", 1e-8)) * sc, "scale": sc,
           "Vfix": _fixed_V(opts, Vopt, plant.m),
           "kappa": None if opts.get("L_bound") is None else float(opts["L_bound"]), "T": T, "solvers": _solvers(opts),
           "kr": Vopt.shape[0], "vertex_deltas": deltas, "ref": (Lo, Vopt), "closed_loop": K, "tracking": tracking,
           "deadline": _deadline(opts) if deadline is None else deadline, "expired": False}
    return ctx, T


def _nb_blocks(pl, E, F, G, H, J, controller) -> dict:
    """The Δ channel of the norm-bounded designs in the error system x_o = [x_ref; x_l; e]: ``Ex`` (x_l rows of
    φ), ``Gn`` = [0, G_z, 0] and ``Hn`` = H_z (:func:`fdi_cli.model.loop.normbounded_loop`; open loop
    Ex = E, Gn = [0, G, 0], Hn = [H, J, 0], the factorisation Ē = [0; E; E − LF] that Alg. 8.1 implies but does not print)."""
    from fdi_cli.model.loop import normbounded_loop

    n, p = pl.n, G.shape[0]
    if controller is None:
        nl = {"Ex": E, "Gz": G, "Hz": np.hstack([H, J, np.zeros((p, pl.kf))])}
    else:
        nl = normbounded_loop(pl, E, F, G, H, J, controller)
        if np.max(np.abs(nl["Dzphi"]), initial=0.0) > defaults["direct_lft_rtol"] * max(1.0, float(np.max(np.abs(H)))):
            raise MethodNotApplicable("refmodel-normbounded", "in the declared closed loop Δ's output z = G x + H u "
                                      "+ J d depends directly on φ = Δ z (H · controller feedthrough · F ≠ 0): the "
                                      "uncertainty loop is algebraic and Lemma 8.1 does not apply; declare the "
                                      "uncertainty without the H·D_c·F path")
    return {"Ex": nl["Ex"], "Gn": np.hstack([np.zeros((p, n)), nl["Gz"], np.zeros((p, n))]), "Hn": nl["Hz"]}


def _deadline(opts) -> float:
    """time.monotonic() at which the budget ``time_limit`` (option) from now is spent."""
    return time.monotonic() + float(opts.get("time_limit", TIME_LIMIT))


def _stalled(new: float, old: float) -> bool:
    """Whether a refinement round lowered the certified γ by less than the refine_rtol tolerance (relative): the rounds end."""
    return new > old * (1 - defaults["refine_rtol"])


def _expired(ctx) -> bool:
    """Whether the refinement's time budget (option ``time_limit``) is spent; remembered for the report."""
    ctx["expired"] = ctx["expired"] or time.monotonic() > ctx["deadline"]
    return ctx["expired"]


def _refmodel_sdp(plant, Lopt, Vopt, opts, vertex_deltas=None, nb=None, deadline=None, common=True):
    """Alg. 8.2 (``vertex_deltas``, CT/DT) or Alg. 8.1 / Remark 8.4 (``nb``: NormBounded), solved in
    scaled coordinates, followed by ``refine`` rounds of analysis/synthesis (full P at fixed (L, V),
    then (L, V) at fixed P — each step keeps the previous point feasible, so the certified γ never
    increases; the nominal unified gain is a second starting point), and, for polytopes with
    ``lyapunov: vertex``, the parameter-dependent rounds of :func:`_refine_vertex`. Returns (L, V, γ, info)
    in the original coordinates; γ is the (common or piecewise vertex-dependent) certificate of the
    returned (L, V). ``common=False`` (the vertex loops have no common Lyapunov matrix, so every common-P LMI is
    infeasible): straight to the parameter-dependent rounds from the nominal unified gain."""
    ctx, T = refmodel_context(plant, Lopt, Vopt, opts, vertex_deltas, nb, deadline)
    Lo = ctx["ref"][0]
    rounds = int(opts.get("refine", REFINE_ROUNDS))
    if not common:
        g0, info = None, {"blockdiag_error": "skipped: no common Lyapunov matrix of the vertex loops", "solver": None,
                          "status": None, "lmi_margins": {}}
        history, starts = [], []
        ranked = [(Lo, Vopt, math.inf, "unified")]
        best = ranked[0]
    try:
        if not common:
            raise _SkipCommon
        L0, V0, g0, info = _synth_blockdiag(ctx)
        history = [("Alg. 8.x block-diagonal P", g0)]
        _progress(ctx, "block-diagonal LMI", g0)
        starts = [(L0, V0, "LMI")]
    except _SkipCommon:
        pass
    except NumericsError as exc:
        # typically the infimum is approached with P33 → 0 (‖L‖ → ∞) and the solver stops inaccurate;
        # the refinement from the nominal unified gain still yields a certified design
        if rounds == 0:
            raise
        g0, info = None, {"blockdiag_error": str(exc), "solver": None, "status": None, "lmi_margins": {}}
        history, starts = [("Alg. 8.x block-diagonal P: failed", float("nan"))], []
    finals = []
    if common and (ctx["Vfix"] is None or np.allclose(ctx["Vfix"], Vopt)):
        if opts.get("L_bound") is None or np.linalg.norm(Lopt, 2) <= float(opts["L_bound"]):
            starts.append((Lo, Vopt, "unified"))
    for L, V, label in starts:
        if finals and math.isfinite(min(f[2] for f in finals)) and _expired(ctx):
            break
        try:
            ga, P = _analysis(ctx, L, V)
        except NumericsError:  # no common-P certificate: the vertex-dependent refinement may still find one
            finals.append((L, V, math.inf, label))
            continue
        history.append((f"{label}: full-P analysis", ga))
        for _ in range(rounds):
            if _expired(ctx):
                break
            try:
                L1, V1, _g = _synth_fixed(ctx, {"P": P})
                ga1, P1 = _analysis(ctx, L1, V1)
            except NumericsError:
                break
            history.append((f"{label}: (L, V) at fixed P, re-analysed", ga1))
            _progress(ctx, f"{label}: common-P round", ga1)
            stalled = _stalled(ga1, ga)
            if ga1 <= ga:
                L, V, ga, P = L1, V1, ga1, P1
            if stalled:
                break
        finals.append((L, V, ga, label))
    if common:
        ranked = sorted(finals, key=lambda c: c[2])
        best = ranked[0] if ranked else None
    if best is not None and nb is None and opts.get("lyapunov", "vertex") == "vertex":
        for cand in ranked:  # the best common-P design; the other starts only while none is certified
            if math.isfinite(best[2]) and _expired(ctx):
                break
            r = _refine_vertex(ctx, *cand, int(opts.get("vertex_rounds", VERTEX_ROUNDS)), history,
                               int(opts.get("pieces", 8)))
            if r is not None and r[2] < best[2]:
                best = r
            if math.isfinite(best[2]):
                break
    if best is None or not math.isfinite(best[2]):
        n_o, verts = ctx["data"][0].order, len(ctx["data"])
        pieces = (f", nor by the piecewise certificates on up to {int(opts.get('pieces', 8))} pieces"
                  if nb is None and opts.get("lyapunov", "vertex") == "vertex" else "")
        raise NumericsError(f"reference-model design: no candidate (L, V) (the LMI's, the nominal unified gain "
                            f"‖L_opt‖₂ = {np.linalg.norm(Lopt, 2):.3g}) could be certified by the full-P analysis LMI "
                            f"({n_o} states, {verts} vertex system(s)){pieces}: the solver stopped with a numerical "
                            "error or reported infeasibility. Try solver: SCS, a smaller uncertainty, or a "
                            "better-conditioned model")
    L, V, gamma, label = best
    info.update({"gamma_blockdiag_lmi": g0, "refinement": [(h, float(v)) for h, v in history],
                 "selected_start": label, "state_coordinates_cond": float(np.linalg.cond(T)),
                 "time_limit_reached": ctx["expired"],
                 "lyapunov": "parameter-dependent (piecewise)" if label.endswith(VERTEX_TAG) else "common P"})
    return T @ L, V, gamma, info


VERTEX_TAG = " + vertex P_i"


class _SkipCommon(Exception):
    """The common-P stages are skipped (no common Lyapunov matrix of the vertex loops)."""


def _progress(ctx, what: str, gamma) -> None:
    """One line per refinement round on stderr when it is a terminal (the time budget in view)."""
    import sys

    if not sys.stderr.isatty():
        return
    left = ctx["deadline"] - time.monotonic()
    g = f"{gamma:.6g}" if gamma is not None and math.isfinite(gamma) else "none"
    print(f"  refinement: {what}: γ = {g} ({max(left, 0.0):.0f} s of the time budget left)", file=sys.stderr,
          flush=True)


def _refine_vertex(ctx, L, V, ga, label, rounds, history, max_pieces):
    """Parameter-dependent rounds after the common-P ones, from the best common-P design.

    Analysis at fixed (L, V) per piece (:func:`fdi_cli.analysis.robust.piece_certificate`: a common P, or the
    extended BRL with slack G and vertex P_i when that is tighter and small enough); while the worst piece's bound
    exceeds the gains at its own vertices (by 1e-3) and fewer than ``max_pieces`` exist, it is bisected along its
    longest edge (a piecewise parameter-dependent Lyapunov function); then (L, V) at the fixed certificates of all
    pieces, and re-analysis. γ never increases. Skipped when the common-P γ already equals the worst vertex gain
    (a lower bound). Returns (L, V, γ, label) or None."""
    from fdi_cli.analysis.robust import bisect_pieces, tighten_worst
    from fdi_cli.numerics.norms import hinf_norm

    ps = ctx["plant"]
    lower = max(hinf_norm(dd.system(L, V, ps.ts if ps.discrete else None)) for dd in ctx["data"])
    if ga <= lower * (1 + 1e-6):
        return None
    vx = ctx["vertex_deltas"] if ctx["closed_loop"] is None else [dd.loop for dd in ctx["data"]]
    X = np.array([np.concatenate([np.ravel(d[k]) for k in sorted(d)]) for d in vx])

    def tighten(p):  # at the current (L, V): also in the re-analysis rounds below
        return _analysis_piece(ctx, L, V, _piece_data(ctx, p["W"]), tighten=True)

    def stop():
        return _expired(ctx)

    pieces = bisect_pieces(lambda W, parent: _analysis_piece(ctx, L, V, _piece_data(ctx, W),
                                                             eps=None if parent is None else parent.get("eps")),
                           X, max_pieces, tighten=tighten, stop=stop)
    gp = max(p["gamma"] for p in pieces)
    if not math.isfinite(gp):
        return None
    history.append((f"{label}: parameter-dependent analysis, {len(pieces)} piece(s), "
                    f"{sum('G' in p or 'P_vertices' in p for p in pieces)} with vertex P_i", gp))
    for _ in range(rounds):
        if _expired(ctx):
            break
        try:
            L1, V1, g1 = _synth_fixed(ctx, {"pieces": pieces})
        except NumericsError:
            break
        history.append((f"{label}: (L, V) at the fixed certificates of the pieces", g1))
        _progress(ctx, f"{label}: parameter-dependent round", g1)
        if g1 >= gp:
            break
        stalled = _stalled(g1, gp)
        L, V, gp = L1, V1, g1
        if stalled:
            break
        try:
            pieces = tighten_worst([{"W": p["W"], **_analysis_piece(ctx, L, V, _piece_data(ctx, p["W"]),
                                                                    eps=p.get("eps"))} for p in pieces], tighten,
                                   stop)
        except NumericsError:
            break
        gp = min(gp, max(p["gamma"] for p in pieces))  # both certify (L, V); the pieces seed the next round
    return L, V, gp, label + VERTEX_TAG


def _val(x):
    return x if isinstance(x, np.ndarray) else np.asarray(x.value, float)


def _rows(ctx, dd, PA, PB, C, D, P, g, eps, Lx, Fy):
    from fdi_cli.analysis.robust import brl_blocks, robustify

    nb = ctx["nb"]
    rows = brl_blocks(P, PA, PB, C, D, g, ctx["plant"].discrete, squared=nb is not None)
    if nb is not None:
        if ctx["plant"].discrete:
            rows = robustify(rows, [Lx, None, None, Fy], [None, nb["Gn"], nb["Hn"], None], eps)
        else:
            rows = robustify(rows, [Lx, None, Fy], [nb["Gn"], nb["Hn"], None], eps)
    return rows


def _Ebar(ctx, L):
    nb, n = ctx["nb"], ctx["plant"].n
    return np.vstack([np.zeros((n, nb["q"])), nb["Ex"], nb["E"] - L @ nb["F"]])


def _synth_blockdiag(ctx):
    """The design LMI of the book: P = blkdiag(P_xx, P33), Y = P33 L ((8.38)/(8.29) linearised)."""
    import cvxpy as cp

    from fdi_cli.analysis.robust import I, Z, bmat, neg_def, symm
    from fdi_cli.numerics.lmi import solve, verify_definite

    ps, data, nb, mg = ctx["plant"], ctx["data"], ctx["nb"], ctx["mg"]
    n, m = ps.n, ps.m
    nx = data[0].order - n  # [x_ref; x_l]
    Pxx = cp.Variable((nx, nx), symmetric=True)
    P33 = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, m))
    V = cp.Variable((ctx["kr"], m)) if ctx["Vfix"] is None else ctx["Vfix"]
    g = cp.Variable()
    eps = cp.Variable() if nb is not None else None

    def rows_for(dd, Pxx_, P33_, Y_, V_, g_, eps_):
        PA, PB, C, D = dd.products(Pxx_, P33_, Y_, V_)
        P = bmat([[Pxx_, Z(nx, n)], [Z(n, nx), P33_]])
        Lx = Fy = None
        if nb is not None:
            Lx = bmat([[Pxx_ @ np.vstack([np.zeros((n, nb["q"])), nb["Ex"]])], [P33_ @ nb["E"] - Y_ @ nb["F"]]])
            Fy = -(V_ @ nb["F"])
        return _rows(ctx, dd, PA, PB, C, D, P, g_, eps_, Lx, Fy)

    cons = [Pxx >> mg * I(nx), P33 >> mg * I(n)]
    sizes = []
    for dd in data:
        M = bmat(rows_for(dd, Pxx, P33, Y, V, g, eps))
        sizes.append(M.shape[0])
        cons.append(neg_def(M, mg))
    if eps is not None:
        cons.append(eps >= mg)
    if ctx["kappa"] is not None:  # ‖L̃‖ ≤ κ/‖T‖₂ implies ‖L‖ = ‖T L̃‖ ≤ κ in the original coordinates
        mu = cp.Variable()
        k = float(ctx["kappa"]) / float(np.linalg.norm(ctx["T"], 2))
        cons += [P33 >> mu * I(n), mu >= mg, symm(bmat([[P33, Y], [Y.T, k ** 2 * mu * I(m)]])) >> 0]

    def verify():
        Pxv, P3v, Yv, Vv, gv = _val(Pxx), _val(P33), _val(Y), _val(V), float(g.value)
        ev = float(eps.value) if eps is not None else None
        out = {"P_xx": verify_definite(Pxv, "P_xx", 1), "P33": verify_definite(P3v, "P33", 1)}
        for i, dd in enumerate(data):
            name = "(8.29) robust BRL" if nb is not None else f"N_{i + 1} ≺ 0 (8.39)/(8.43)"
            out[name] = verify_definite(bmat(rows_for(dd, Pxv, P3v, Yv, Vv, gv, ev)), name, -1)
        return out

    what = ("Alg. 8.1 / Thm 8.1 (8.29), reference-model FDF, norm-bounded" if nb is not None
            else f"Alg. 8.2 {'(8.40)–(8.43) DT' if ps.discrete else '(8.37)–(8.39)'}, reference-model FDF, polytopic")
    try:
        res = solve(cp.Minimize(g), cons, solvers=ctx["solvers"], what=what, verify=verify)
    except NumericsError as exc:
        raise NumericsError(f"{exc}. Possible causes: no common quadratic Lyapunov function of the plant over the "
                            "uncertainty (quadratic stability fails), or the norm cap L_bound is too tight") from None
    L = np.linalg.solve(_val(P33), _val(Y))
    gv = float(g.value)
    gamma = math.sqrt(max(gv, 0.0)) if nb is not None else gv
    info = {"solver": res.solver, "status": res.status, "lmi_margins": res.checks, "lmi_sizes": sizes,
            "eps": float(eps.value) if eps is not None else None}
    return L, _val(V), gamma, info


def _analysis(ctx, L, V):
    """Full-P certificate of ‖r_ref − r‖ at fixed (L, V): (γ, P) (Lemma 8.2 / Lemma 8.1 + BRL). Polytopes: the first
    solver only, as in :func:`_synth_fixed` (these are refinement steps; a failure ends the refinement)."""
    from fdi_cli.analysis.robust import robust_hinf_normbounded, robust_hinf_polytopic

    ps, nb = ctx["plant"], ctx["nb"]
    ts = ps.ts if ps.discrete else None
    systems = [dd.system(L, V, ts) for dd in ctx["data"]]
    if nb is None:
        r = robust_hinf_polytopic(systems, solvers=interior_point(ctx["solvers"]), scale_states=False)
        return r["gamma_lmi"], r["P"]
    r = robust_hinf_normbounded(systems[0], _Ebar(ctx, L), -V @ nb["F"], nb["Gn"], nb["Hn"], solvers=ctx["solvers"],
                                scale_states=False)
    return r["gamma"], r["P"]


def _synth_fixed(ctx, cert: dict):
    """(L, V, γ) at fixed Lyapunov certificates, where the BRL is linear in (L, V, γ, ε):

    * ``{"P": P}`` — a common full P (Lemma 8.2 / Lemma 8.1 + BRL);
    * ``{"pieces": [{"data", "G", "eps"} or {"data", "P_vertices"} or {"data", "P"}, …]}`` — per piece of the
      polytope, a common P of the piece; or the slack G of the extended BRL
      (:func:`fdi_cli.analysis.robust.extended_brl_blocks`) with free matrices P_i at the piece's vertices
      (polytopes only): G A_o = G [A_xx; A_e0] − G_e L A_e1 stays linear in L; or fixed vertex matrices P_i of
      the Ramos–Peres pairs (:func:`fdi_cli.analysis.robust.robust_hinf_polytopic_pq`).
    """
    import cvxpy as cp

    from fdi_cli.analysis.robust import I, bmat, extended_brl_blocks, symm, vertex_pairs
    from fdi_cli.numerics.lmi import solve_backoff, verify_definite

    ps, nb, mg = ctx["plant"], ctx["nb"], ctx["mg"]
    n, m = ps.n, ps.m
    no = ctx["data"][0].order
    L = cp.Variable((n, m))
    V = cp.Variable((ctx["kr"], m)) if ctx["Vfix"] is None else ctx["Vfix"]
    g = cp.Variable()
    eps = cp.Variable() if nb is not None else None
    # blocks: constraint terms [(vertex data, matrix multiplying A_o from the left, Lyapunov matrix)], ε, the free
    # P_i of an extended BRL (None: fixed-P BRL, the sum of the terms ≺ 0)
    blocks = []
    for p in cert.get("pieces", [{"P": cert.get("P"), "data": ctx["data"]}]):
        data = p["data"]
        if "G" in p:
            for dd in data:
                Pi = cp.Variable((no, no), symmetric=True)
                blocks.append(([(dd, p["G"], Pi)], p["eps"], Pi))
        elif "P_vertices" in p:  # Ramos–Peres pairs: M(P_i, S_j) + M(P_j, S_i) ≺ 0
            Pv = p["P_vertices"]
            for i, j in vertex_pairs(len(data)):
                terms = [(data[j], Pv[i], Pv[i])] + ([(data[i], Pv[j], Pv[j])] if i != j else [])
                blocks.append((terms, None, None))
        else:
            blocks.extend(([(dd, p["P"], p["P"])], None, None) for dd in data)

    def rows_for(term, P_, L_, V_, g_, eps_, ew, extended):
        dd, W, _ = term
        We = W @ dd.Le
        WA = W @ dd.A0 - We @ L_ @ dd.A1
        WB = W @ dd.B0 - We @ L_ @ dd.B1
        C, D = dd.C0 - V_ @ dd.C1, dd.Dc0 - V_ @ dd.Dc1
        if extended:
            return extended_brl_blocks(P_, W, WA, WB, C, D, g_, ps.discrete, ew)
        Lx = Fy = None
        if nb is not None:
            Lx = W @ dd.S @ np.vstack([np.zeros((n, nb["q"])), nb["Ex"], nb["E"]]) - We @ L_ @ nb["F"]
            Fy = -(V_ @ nb["F"])
        return _rows(ctx, dd, WA, WB, C, D, P_, g_, eps_, Lx, Fy)

    def block_matrix(b, L_, V_, g_, eps_, Pfree=None):
        terms, ew, Pvar = b  # an extended BRL has its own free P_i (DT: ε is None)
        return sum(bmat(rows_for(t, t[2] if Pfree is None else Pfree, L_, V_, g_, eps_, ew, Pvar is not None))
                   for t in terms)

    mu = cp.Variable()  # strictness margin (≥ mg), maximised when the optimum must be backed off
    cons = [mu >= mg]
    for b in blocks:
        M = block_matrix(b, L, V, g, eps)
        cons.append(symm(M) << -mu * I(M.shape[0]))
    cons += [b[2] >> mu * I(no) for b in blocks if b[2] is not None]
    if eps is not None:
        cons.append(eps >= mg)
    if ctx["kappa"] is not None:  # ‖T L̃‖₂ ≤ κ: the cap on L in the original coordinates
        k = float(ctx["kappa"])
        cons.append(symm(bmat([[k * I(n), ctx["T"] @ L], [(ctx["T"] @ L).T, k * I(m)]])) >> 0)
    def verify():
        ev = float(eps.value) if eps is not None else None
        out = {}
        for i, b in enumerate(blocks):
            kind = "extended BRL" if b[2] is not None else "fixed-P BRL"
            Pfree = None if b[2] is None else _val(b[2])
            out[f"{kind} {i}"] = verify_definite(block_matrix(b, _val(L), _val(V), float(g.value), ev, Pfree),
                                                 f"{kind} {i}", -1)
            if b[2] is not None:
                out[f"P_{i}"] = verify_definite(Pfree, f"P_{i}", 1)
        return out

    solve_backoff(g, mu, cons, verify, solvers=interior_point(ctx["solvers"]), margin_cap=1e-3 * ctx["scale"],
                  what="reference-model design, (L, V) at fixed Lyapunov certificates")
    gv = float(g.value)
    return _val(L), _val(V), (math.sqrt(max(gv, 0.0)) if nb is not None else gv)


def _analysis_piece(ctx, L, V, data, eps=None, tighten=False) -> dict:
    """Certificate of ‖r_ref − r‖ at fixed (L, V) on the piece of the polytope spanned by the vertex ``data``
    (:func:`fdi_cli.analysis.robust.piece_certificate`, the Ramos–Peres pairs deferred; ``tighten``: those pairs
    alone): {gamma, lower (max vertex gain), data, P | G, eps | P_vertices, deferred}."""
    from fdi_cli.analysis.robust import piece_certificate, robust_hinf_polytopic_pq

    ps = ctx["plant"]
    systems = [dd.system(L, V, ps.ts if ps.discrete else None) for dd in data]
    r = (robust_hinf_polytopic_pq(systems, solvers=ctx["solvers"]) if tighten
         else piece_certificate(systems, solvers=ctx["solvers"], eps_values=eps, defer=True))
    cert = ({"G": r["G"], "eps": r["eps"]} if "G" in r else {"P_vertices": r["P_vertices"]} if "P_vertices" in r
            else {"P": r["P"]})
    return {"gamma": r["gamma_lmi"], "lower": r["vertex_gamma_lower"], "data": data,
            "deferred": r.get("deferred", False), **cert}


def _piece_data(ctx, W) -> list:
    """RefModelData at the vertices of a sub-simplex (rows of W: barycentric weights; the loop blocks are affine
    in the weights, in closed loop as the hull of the vertex loops)."""
    from fdi_cli.model.loop import combine_vertices

    loops, (Lo, Vo) = [dd.loop for dd in ctx["data"]], ctx["ref"]
    return [RefModelData(ctx["plant"], Lo, Vo, loop=combine_vertices(loops, w), tracking=ctx["tracking"]) for w in W]


def _common_checks(plant, unc, gen, L, V, opts, stop=None) -> tuple[dict, list]:
    """Independent certificate of the d → r gain of the exported generator over the uncertainty (``stop()``: the
    time budget, which ends the splitting of the polytope)."""
    from fdi_cli.analysis.robust import generator_hinf_bound

    checks, warnings = {}, []
    cl = np.linalg.eigvals(plant.A - L @ plant.C)
    checks["eig_A_minus_LC"] = [complex(z) for z in np.round(cl, 10)]
    checks["L_norm"] = float(np.linalg.norm(L, 2))
    if plant.kd:
        try:
            cert = generator_hinf_bound(plant, unc, gen, "d", solvers=_solvers(opts), stop=stop)
            checks["certified_gamma_dr"] = cert["gamma"]
            checks["certified_gamma_dr_lemma"] = cert["lemma"]
            checks["certified_gamma_dr_margins"] = cert["margins"]
            if "worst_vertex" in cert:
                checks["dr_vertex_gains"] = cert["vertex_gains"]
                checks["dr_worst_vertex"] = cert["worst_vertex"]
        except NumericsError as exc:
            checks["certified_gamma_dr"] = None
            warnings.append(f"no robust d → r certificate: {exc}")
    kappa = opts.get("L_bound")
    if kappa is not None and checks["L_norm"] > float(kappa) * (1 + 1e-6):
        raise NumericsError(f"norm cap violated after the solve: ‖L‖₂ = {checks['L_norm']:.6g} > L_bound = {kappa}")
    return checks, warnings




def postfilter_collapse(plant, gen, V, Vref) -> tuple[dict, str | None]:
    """Whether the design's post-filter collapsed (Sec. 8.3: min ‖r_ref − r‖ is attained trivially by r → 0 when the
    uncertainty is too large to track r_ref): ‖V‖₂ or the nominal ‖f → r‖∞ of the exported generator below
    defaults["collapse_rtol"] of the reference's. Returns (checks, warning or None); every Ch. 8 design reports it."""
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import hinf_norm

    nv, nr = float(np.linalg.norm(V, 2)), float(np.linalg.norm(Vref, 2))
    checks = {"V_norm": nv, "V_ref_norm": nr}
    why = None
    if nv < defaults["collapse_rtol"] * nr:
        why = f"‖V‖₂ = {nv:.2e} against ‖V_ref‖₂ = {nr:.3g}"
    elif plant.kf:
        try:
            rf = hinf_norm(internal_form(plant, gen).block("f"))
            checks["nominal_fr_hinf"] = rf
            if rf < defaults["collapse_rtol"] * nr * max(float(np.linalg.norm(plant.Ff, 2)), 1e-300) and not np.any(plant.Ef):
                why = f"nominal ‖f → r‖∞ = {rf:.2e}"
        except NumericsError:
            pass
    checks["postfilter_collapse"] = why is not None
    if why is None:
        return checks, None
    return checks, (f"the post-filter collapsed ({why}): r ≈ 0, so the residual is useless although the certificate "
                    "holds; fix V (option V: opt or identity), give a smaller uncertainty or the norm cap L_bound")


def certificate(checks: dict, plant) -> dict | None:
    """The robust certificate of a Ch. 8 design for ``fdi export --json``: the certified d → r gain γ of the exported
    generator, the lemma, the uncertainty it covers (constant or time-varying parameters) and the loop (open, or
    closed by the declared controller); None when the design has none."""
    from fdi_cli.model.loop import controller_of
    from fdi_cli.model.uncertainty import get_uncertainty

    if "certified_gamma_dr" not in checks and "gamma_ref" not in checks:
        return None
    unc = get_uncertainty(plant)
    lemma = str(checks.get("certified_gamma_dr_lemma") or "")
    covers = ("constant uncertain parameters" if "constant" in lemma else
              "time-varying uncertain parameters (common Lyapunov matrix)" if lemma else None)
    return {"gamma_dr": checks.get("certified_gamma_dr"), "lemma": lemma or None, "covers": covers,
            "gamma_ref": checks.get("gamma_ref"), "uncertainty": getattr(unc, "kind", None),
            "loop": "closed (declared controller)" if controller_of(plant) is not None else "open",
            "postfilter_collapse": checks.get("postfilter_collapse")}


def _budget_warnings(info: dict, opts) -> list[str]:
    if not info.get("time_limit_reached"):
        return []
    return [f"the refinement stopped at its time budget (time_limit = {float(opts.get('time_limit', TIME_LIMIT)):g} s): γ_ref "
            "is certified for the design returned, a larger time_limit may lower it"]


#: plants sampled from the polytope (Dirichlet(1) weights) whose loops must be stable before any LMI is set up
HULL_SAMPLES = 200


def _require_hull_stability(plant, poly) -> None:
    """Every certificate over the polytope needs every plant of it stable in its loop (necessary, milliseconds):
    the vertex loops are checked by :func:`_stability_defect`, here HULL_SAMPLES seeded points of the hull."""
    rng = np.random.default_rng(0)
    what = "spectral radius" if plant.discrete else "spectral abscissa"
    for i, pv in enumerate(poly.sample(plant, HULL_SAMPLES, rng, include_vertices=False)):
        v, bad = _abscissa(loop_matrix(pv), plant.discrete)
        if bad:
            raise MethodNotApplicable("refmodel-polytopic", f"the loop at a plant inside the polytope (sample {i}) is "
                                      f"unstable ({what} {v:.4g}) although every vertex is stable: no design can be "
                                      "certified over the polytope; shrink or split it")


def _require_quadratic_stability(plant, poly, opts, method, refuse: bool = True) -> str | None:
    """Whether the vertex loops have a common quadratic Lyapunov matrix (necessary for the common-P LMIs of
    Lemma 8.2 / Alg. 8.2 and for their block-diagonal start; one small LMI, seconds). Without one: with ``refuse``
    a NumericsError naming the deciding number (the stability margin the vertices lack,
    :func:`fdi_cli.analysis.robust.common_lyapunov_margin`), else that reason (None: a common matrix exists)."""
    from fdi_cli.analysis.robust import common_lyapunov_margin

    As = [loop_matrix(pv) for pv in poly.vertex_plants(plant)]
    r = common_lyapunov_margin(As, plant.discrete, _solvers(opts))
    if r["exists"]:
        return None
    loop = "closed-loop" if plant.meta.get("controller") is not None else "vertex"
    why = (f"the {loop} vertex matrices are stable but have no common quadratic Lyapunov matrix (quadratic stability "
           f"fails: {r['deciding']}), so the common-P LMIs of Lemma 8.2 / Alg. 8.2 are infeasible; would help: a "
           "smaller polytope, splitting it into sub-polytopes designed separately, or a controller with more "
           "stability margin")
    if refuse:
        raise NumericsError(f"{method}: {why}")
    return why


def _vertex_error_gains(plant, Lopt, Vopt, L, V, loops) -> list[float]:
    from fdi_cli.numerics.norms import hinf_norm

    ts = plant.ts if plant.discrete else None
    return [hinf_norm(RefModelData(plant, Lopt, Vopt, loop=lv).system(L, V, ts)) for lv in loops]


# ---------------------------------------------------------------------------------------------
# refmodel-polytopic (Alg. 8.2)
# ---------------------------------------------------------------------------------------------
POLY_OPTIONS = Map({
    **COMMON_OPTIONS,
    "lyapunov": F(Str("Lyapunov certificate of the refinement: common (one P, the book's Alg. 8.2, valid also for "
                      "time-varying β) or vertex (vertex matrices P_i with one slack G, extended BRL: less conservative, "
                      "valid for constant β)", enum=["common", "vertex"]), default="vertex"),
    "pieces": F(Num("lyapunov: vertex — at most this many sub-polytopes (bisected along the longest edge while the "
                    "certificate of the worst exceeds its vertex gains), each with its own slack G",
                    minimum=1, integer=True), default=8),
    "vertex_rounds": F(Num("lyapunov: vertex — at most this many rounds of (L, V) at the fixed piecewise certificates "
                           f"and re-analysis; a round that lowers γ by less than {defaults['refine_rtol']:.1%} ends them",
                           minimum=0, integer=True), default=VERTEX_ROUNDS),
})


def _refmodel_defect(kinds: tuple):
    """applies(plant) of a reference-model design: the uncertainty kind, the reference model's own
    conditions, robust stability of the plant — the first that fails."""
    def defect(plant) -> str | None:
        return (_kind_defect(plant, kinds) or _reference_defect(plant)
                or _stability_defect(plant, plant_uncertainty(plant)))
    return defect


_poly_defect = _refmodel_defect(("polytopic",))


def design_refmodel_polytopic(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 8.2 ((8.37)–(8.39), CT) and its DT version ((8.40)–(8.43)) with the sign of N38
    corrected; one SDP min γ; L = P33⁻¹Y; γ certifies
    ‖r_ref − r‖₂ < γ‖[u; d; f]‖₂ for every plant of the polytope (common P: also time-varying β). With
    ``lyapunov: vertex`` (default) the design is refined with a piecewise parameter-dependent Lyapunov function:
    per piece of the polytope a common P or vertex matrices with one slack (extended BRL,
    :func:`fdi_cli.analysis.robust.extended_brl_blocks`), which certifies constant β only and is far less
    conservative. The LMIs are solved in the coordinates of :func:`lmi_state_coordinates`."""
    from fdi_cli.analysis.robust import robust_hinf_polytopic
    from fdi_cli.design.optimal.unified import fdf_generator
    from fdi_cli.model.uncertainty import as_polytope

    reason = _poly_defect(plant)
    if reason:
        raise MethodNotApplicable("refmodel-polytopic", reason)
    unc = plant_uncertainty(plant)
    poly = as_polytope(unc, plant)
    from fdi_cli.model.loop import controller_of

    deltas = poly.deltas(plant)
    K = controller_of(plant)
    vertex_mode = opts.get("lyapunov", "vertex") == "vertex"
    _require_hull_stability(plant, poly)
    # seconds: the common-P LMIs need a common Lyapunov matrix; without one only the vertex-dependent rounds remain
    common = _require_quadratic_stability(plant, poly, opts, "refmodel-polytopic", refuse=not vertex_mode)
    Lopt, Vopt, ref = reference_model(plant, opts)
    deadline = _deadline(opts)
    try:
        L, V, gamma, info = _refmodel_sdp(plant, Lopt, Vopt, opts, vertex_deltas=deltas, deadline=deadline,
                                          common=common is None)
    except NumericsError as exc:
        if common is not None:
            raise NumericsError(f"refmodel-polytopic: the vertex-dependent certificates found no design either, and "
                                f"{common}") from None
        raise exc from None
    gen = fdf_generator(plant, L, V)
    ts = plant.ts if plant.discrete else None
    # independent re-certification of γ_ref with a full (unstructured) common P at the designed (L, V)
    loops = [loop_blocks(plant, d, K) for d in deltas]
    err_sys = [RefModelData(plant, Lopt, Vopt, loop=lv).system(L, V, ts) for lv in loops]
    checks = {"gamma_ref_lmi": gamma}
    try:
        cert = robust_hinf_polytopic(err_sys, solvers=_solvers(opts))
        checks["gamma_ref_full_P"] = cert["gamma"]
        checks["gamma_ref_margins"] = cert["margins"]
        gamma_ref = min(gamma, cert["gamma"])
    except NumericsError:
        gamma_ref = gamma
    vg = _vertex_error_gains(plant, Lopt, Vopt, L, V, loops)
    base = _vertex_error_gains(plant, Lopt, Vopt, Lopt, Vopt, loops)
    checks.update({"gamma_ref": gamma_ref, "vertex_gains_ref": vg, "worst_vertex": int(np.argmax(vg)),
                   "reference": ref, "L_opt": Lopt, "V_opt": Vopt, "vertices": poly.count,
                   "unified_worst_vertex_gain_ref": max(base), **info})
    more, warnings = _common_checks(plant, unc, gen, L, V, opts, stop=lambda: time.monotonic() > deadline)
    checks.update(more)
    warnings += _budget_warnings(info, opts)
    if info.get("blockdiag_error"):
        warnings.append("the book's block-diagonal LMI did not return a verified solution (" + info["blockdiag_error"][:160]
                        + " …); the design was obtained by refinement from the nominal unified gain")
    lyap = ("a common P (Lemma 8.2), valid also for time-varying β" if info["lyapunov"] == "common P" else
            "a piecewise parameter-dependent Lyapunov function (per piece of the polytope a common P, or vertex "
            "matrices P_i with one slack G, extended BRL), valid for constant β")
    notes = [f"γ_ref bounds ‖r_ref − r‖₂/‖[u; d; f]‖₂ over the whole polytope, certified with {lyap} "
             "(sufficient only); r_ref is the nominal unified-solution FDF (reference model (8.21))",
             "certified_gamma_dr: robust ‖d → r‖∞ of the exported generator, re-certified independently "
             f"({checks.get('certified_gamma_dr_lemma', 'no certificate')})"]
    coll, why = postfilter_collapse(plant, gen, V, Vopt)
    checks.update(coll)
    warnings += [why] if why else []
    if gamma_ref > max(base) * (1 + 1e-9):
        warnings.append(f"the certified γ_ref = {gamma_ref:.4g} exceeds the worst vertex gain {max(base):.4g} of the "
                        "nominal unified design (a lower bound of its worst case): the polytope is not exploited better")
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    rg = ResidualGenerator(gen, "refmodel-polytopic", opts, names, {"L": L, "V": V, "L_opt": Lopt, "V_opt": Vopt})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


# ---------------------------------------------------------------------------------------------
# refmodel-normbounded (Alg. 8.1)
# ---------------------------------------------------------------------------------------------
NB_OPTIONS = Map(dict(COMMON_OPTIONS))


_nb_defect = _refmodel_defect(("norm_bounded",))


def design_refmodel_normbounded(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 8.1 / Alg. 8.1 ((8.29) linearised to a 7×7 block LMI,
    ΔA_o factorisation reconstructed: Ē = [0; E; E − LF], Ḡ = [0, G, 0], H̄ = [H, J, 0]); DT: Remark 8.4
    (Lemma 7.9 + Lemma 8.1, the form of Thm 9.2). G, H, J are multiplied by the σ_max bound."""
    from fdi_cli.analysis.robust import robust_hinf_normbounded
    from fdi_cli.design.optimal.unified import fdf_generator

    reason = _nb_defect(plant)
    if reason:
        raise MethodNotApplicable("refmodel-normbounded", reason)
    unc = plant_uncertainty(plant)
    Lopt, Vopt, ref = reference_model(plant, opts)
    L, V, gamma, info = _refmodel_sdp(plant, Lopt, Vopt, opts, nb=unc)
    gen = fdf_generator(plant, L, V)
    ts = plant.ts if plant.discrete else None
    from fdi_cli.model.loop import controller_of

    K = controller_of(plant)
    dd = RefModelData(plant, Lopt, Vopt, loop=loop_blocks(plant, None, K))
    err = dd.system(L, V, ts)
    n = plant.n
    checks = {"gamma_ref_lmi": gamma}
    nbl = _nb_blocks(plant, unc.E, unc.F, unc.Gs, unc.Hs, unc.Js, K)
    Ebar = np.vstack([np.zeros((n, unc.q)), nbl["Ex"], unc.E - L @ unc.F])
    Gn, Hn = nbl["Gn"], nbl["Hn"]
    try:
        cert = robust_hinf_normbounded(err, Ebar, -V @ unc.F, Gn, Hn, solvers=_solvers(opts))
        checks["gamma_ref_full_P"] = cert["gamma"]
        checks["gamma_ref_margins"] = cert["margins"]
        gamma_ref = min(gamma, cert["gamma"])
    except NumericsError:
        gamma_ref = gamma
    checks.update({"gamma_ref": gamma_ref, "reference": ref, "L_opt": Lopt, "V_opt": Vopt,
                   "delta_bound_sigma_max": unc.bound, **info})
    more, warnings = _common_checks(plant, unc, gen, L, V, opts)
    checks.update(more)
    warnings += _budget_warnings(info, opts)
    coll, why = postfilter_collapse(plant, gen, V, Vopt)
    checks.update(coll)
    warnings += [why] if why else []
    if checks["L_norm"] > 1e3 * max(1.0, float(np.linalg.norm(Lopt, 2))):
        warnings.append(f"‖L‖₂ = {checks['L_norm']:.3g} is very large (typical of Alg. 8.1); "
                        "consider the option L_bound")
    notes = ["γ_ref bounds ‖r_ref − r‖₂/‖[u; d; f]‖₂ for every Δ with σ_max(Δ) ≤ bound (Thm 8.1, also time varying)"]
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    rg = ResidualGenerator(gen, "refmodel-normbounded", opts, names, {"L": L, "V": V, "L_opt": Lopt, "V_opt": Vopt})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


# ---------------------------------------------------------------------------------------------
# uncertainty-as-disturbance (Sec. 8.2)
# ---------------------------------------------------------------------------------------------
UAD_OPTIONS = Map({
    "base": F(Str("the Ch. 7 (or any) design method applied to the extended plant"), default="unified"),
    "base_options": F(Dict(AnyValue("option of the base method"))),
    "weight": F(Num("weight w of φ in E_d̃ = [w E, E_d], F_d̃ = [w F, F_d] (book: 1)", exclusive_minimum=0),
                default=1.0),
    "solver": COMMON_OPTIONS["solver"],
})


def _uad_defect(plant) -> str | None:
    r = _kind_defect(plant, ("norm_bounded",))
    if r:
        return r
    return None


def design_uncertainty_as_disturbance(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 8.2, (8.17)–(8.18): d̃ = [φ; d], E_d̃ = [E, E_d], F_d̃ = [F, F_d], then the
    base method (default the unified solution, Thm 7.16/7.18) on the extended plant. Conservative:
    the structure of Δ is ignored and φ depends on x (Remark 8.1)."""
    from fdi_cli.design.registry import get_method
    from fdi_cli.model.plant import DisturbanceGroup

    reason = _uad_defect(plant)
    if reason:
        raise MethodNotApplicable("uncertainty-as-disturbance", reason)
    unc = plant_uncertainty(plant)
    w = float(opts.get("weight", 1.0))
    base_name = opts.get("base", "unified")
    if base_name == "uncertainty-as-disturbance":
        raise MethodNotApplicable("uncertainty-as-disturbance", "base cannot be uncertainty-as-disturbance itself")
    try:
        base = get_method(base_name)
    except KeyError:
        raise MethodNotApplicable("uncertainty-as-disturbance", f"unknown base method {base_name!r}") from None
    q = unc.q
    groups = (DisturbanceGroup("phi", tuple(range(q))),) + tuple(
        replace(g, cols=tuple(c + q for c in g.cols)) for g in plant.disturbances)
    ext = replace(plant, Ed=np.hstack([w * unc.E, plant.Ed]), Fd=np.hstack([w * unc.F, plant.Fd]),
                  disturbances=groups, meta={k: v for k, v in plant.meta.items() if k != "uncertainty"})
    why = base.applies(ext)
    if why is not None:
        raise MethodNotApplicable("uncertainty-as-disturbance", f"base method {base_name!r} does not apply to the "
                                  f"extended plant (E_d̃ = [E, E_d], F_d̃ = [F, F_d]): {why}")
    from fdi_cli.model.options import validate_options

    bopts = validate_options(base.options, opts.get("base_options") or {}, "design", None)
    res = base.design(ext, bopts)
    gen = res.generator
    L = gen.matrices.get("L")
    checks = {f"base_{k}": v for k, v in res.checks.items() if np.isscalar(v)}
    checks["base_method"] = base_name
    warnings = list(res.warnings)
    from fdi_cli.analysis.robust import generator_hinf_bound

    if plant.kd:
        try:
            cert = generator_hinf_bound(plant, unc, gen.system, "d", solvers=_solvers(opts))
            checks["certified_gamma_dr"] = cert["gamma"]
            checks["certified_gamma_dr_lemma"] = cert["lemma"]
            checks["certified_gamma_dr_margins"] = cert["margins"]
        except NumericsError as exc:
            checks["certified_gamma_dr"] = None
            warnings.append(f"no robust d → r certificate: {exc}")
    if L is not None:
        checks["L_norm"] = float(np.linalg.norm(L, 2))
    rg = ResidualGenerator(gen.system, "uncertainty-as-disturbance", opts, gen.residuals,
                           dict(gen.matrices), gen.groups, gen.signatures, gen.estimates)
    notes = [f"Sec. 8.2: φ = Δ[G H J][x; u; d] modelled as an unknown input (weight {w:g}), base method {base_name}; "
             "conservative (the structure of Δ is ignored, Remark 8.1)"] + list(res.notes)
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


METHODS = [
    Method(
        name="refmodel-polytopic",
        section="Ding 2008, Sec. 8.3.3, Alg. 8.2 ((8.37)–(8.43), CT and DT)",
        summary="reference-model FDF robust over a polytope: min ‖r_ref − r‖ (unified-solution reference), "
                "common P then vertex-dependent P_i",
        options=POLY_OPTIONS,
        conditions="polytopic (or parametric) uncertainty declared; every vertex stable; (C, A) detectable",
        applies=_poly_defect,
        design=design_refmodel_polytopic,
        priority=3,
        uses_uncertainty=True,
    ),
    Method(
        name="refmodel-normbounded",
        section="Ding 2008, Sec. 8.3.2, Thm 8.1, Alg. 8.1 ((8.29)); DT by Remark 8.4",
        summary="reference-model FDF robust against norm-bounded Δ: min ‖r_ref − r‖ by Lemma 8.1 + BRL",
        options=NB_OPTIONS,
        conditions="norm-bounded uncertainty declared; the plant robustly stable; (C, A) detectable",
        applies=_nb_defect,
        design=design_refmodel_normbounded,
        priority=2,
        uses_uncertainty=True,
    ),
    Method(
        name="uncertainty-as-disturbance",
        section="Ding 2008, Sec. 8.2, (8.17)–(8.18)",
        summary="norm-bounded uncertainty treated as an extra unknown input, then a Ch. 7 design (default unified)",
        options=UAD_OPTIONS,
        conditions="norm-bounded uncertainty declared; the base method applies to the extended plant",
        applies=_uad_defect,
        design=design_uncertainty_as_disturbance,
        priority=1,
        uses_uncertainty=True,
    ),
]
