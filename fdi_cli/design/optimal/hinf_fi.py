"""H∞ optimal fault identification (Ding 2008, Sec. 7.6, OFIP (7.152)–(7.155)).

Design form (7.156): r = R(p)(M̂_u y − N̂_u u) = R(Ḡ_d d + Ḡ_f f) with the LCF of an FDF with the plain
``fdf`` gain L₀ (Ḡ_d = N̂_d, Ḡ_f = N̂_f), R ∈ RH∞ of full order n. The reference-model form of the OFIP,

    min_R ‖[W − RḠ_f, RḠ_d]‖∞     (W a constant k_f × k_f weight, default I),

is a full-order H∞ filtering problem for ė = A₀e + Ē w, ỹ = Ce + D w, z = W f (w = [d; f]); with the
Lyapunov matrix P = [[Y, Q], [Q, Q]] (Y − Q ≻ 0, Q ≻ 0 — no loss of generality for full-order filters,
filter state transformation) and Â = QA_R, B̂ = QB_R the BRL (Lemma 7.8) of the error system is an LMI
in (Y, Q, Â, B̂, C_R, D_R, γ) [not in the book: the book leaves the OFIP to model matching / Ch. 14].
With the option ``gamma`` the split problem (7.152) is solved instead: minimise β s.t. ‖W − RḠ_f‖∞ < β
and ‖RḠ_d‖∞ < γ with a common P (conservative, multi-objective).

Limitation (7.154)/(7.155): for scalar f, min_R ‖W − RḠ_f‖∞ ≥ |W| at every closed-RHP zero of Ḡ_f
(incl. s = ∞ when F_f = 0) — W = I is then futile (R = 0 is optimal); the zeros and the bound are reported.
Continuous time only. The returned generator has one residual per fault, r_i estimating (W f)_i.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.optimal.unified import fdf_generator
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import unstable_mask
from fdi_cli.numerics.statespace import SS, series
from fdi_cli.spec.schema import F, Map, Matrix, Num

METHOD = "hinf-fi"

OPTIONS = Map({
    "W": F(Matrix("constant weight W (k_f x k_f) of the reference model W f (default I)")),
    "relax": F(Num("relative relaxation of the optimal bound in the conditioning stage", exclusive_minimum=0,
                   maximum=1), default=0.01),
    "gamma": F(Num("robustness bound ‖R Ḡ_d‖∞ < γ (7.152); omitted: min ‖[W − RḠ_f, RḠ_d]‖∞",
                   exclusive_minimum=0)),
})


def _defect(plant) -> str | None:
    from fdi_cli.design.observer_parity.fdf import detectability_defect

    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kf == 0:
        return "the plant has no additive faults to identify"
    if plant.discrete:
        return "hinf-fi is implemented for continuous-time plants only"
    return detectability_defect(plant.A, plant.C, False)


def _error_system(A0, Bw, C, Dw, Wz, Af, Bf, Cf, Df) -> SS:
    """e = W_z w − R ỹ for ė = A₀e + B_w w, ỹ = Ce + D_w w, R = (Af, Bf, Cf, Df)."""
    n, nf = A0.shape[0], Af.shape[0]
    A = np.block([[A0, np.zeros((n, nf))], [Bf @ C, Af]])
    B = np.vstack([Bw, Bf @ Dw])
    Cc = np.hstack([-Df @ C, -Cf])
    return SS(A, B, Cc, Wz - Df @ Dw)


def design_hinf_fi(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 7.6 (7.152)/(7.153) in the reference-model form, solved as a full-order H∞ filter LMI."""
    from fdi_cli.design.observer_parity.fdf import observer_gain
    from fdi_cli.numerics.norms import hinf_norm

    reason = _defect(plant)
    if reason:
        raise MethodNotApplicable(METHOD, reason)
    m, kd, kf = plant.m, plant.kd, plant.kf
    W = np.eye(kf) if opts.get("W") is None else np.asarray(opts["W"], float)
    if W.shape != (kf, kf):
        raise MethodNotApplicable(METHOD, f"option W must be {kf}x{kf}")
    gamma = opts.get("gamma")
    L0, _ = observer_gain(plant, {})
    A0 = plant.A - L0 @ plant.C
    C = plant.C
    Bd, Dd = plant.Ed - L0 @ plant.Fd, plant.Fd
    Bf, Df_ = plant.Ef - L0 @ plant.Ff, plant.Ff
    Bw, Dw = np.hstack([Bd, Bf]), np.hstack([Dd, Df_])
    Wz = np.hstack([np.zeros((kf, kd)), W])
    sol = _filter_lmi(A0, C, (Bd, Dd), (Bf, Df_), W, gamma, opts)
    Qv, Af, Bfl, Cf, Dfl = sol["Q"], sol["A"], sol["B"], sol["C"], sol["D"]
    R = SS(Af, Bfl, Cf, Dfl)
    if not R.is_stable():
        raise NumericsError(f"{METHOD}: the filter R is not stable (Q ill-conditioned?)")
    err_full = _error_system(A0, Bw, C, Dw, Wz, Af, Bfl, Cf, Dfl)
    err_f = _error_system(A0, Bf, C, Df_, W, Af, Bfl, Cf, Dfl)
    err_d = _error_system(A0, Bd, C, Dd, np.zeros((kf, kd)), Af, Bfl, Cf, Dfl) if kd else None
    checks = {"lmi_bound": sol["bound"], "lmi_optimal_bound": sol["optimum"], "relax": sol["relax"],
              "lmi_solver": sol["result"].solver, "lmi_verification": sol["result"].checks,
              "claimed_fi_error_hinf": hinf_norm(err_full), "claimed_fi_fault_error_hinf": hinf_norm(err_f),
              "claimed_Rd_hinf": hinf_norm(err_d) if err_d is not None else 0.0, "gamma": gamma,
              "filter_cond_Q": float(np.linalg.cond(Qv))}
    key = "claimed_fi_error_hinf" if gamma is None else "claimed_fi_fault_error_hinf"
    if checks[key] > sol["bound"] * (1 + 1e-5) + 1e-9:
        raise NumericsError(f"{METHOD}: the swept error norm {checks[key]:.6g} exceeds the LMI bound {sol['bound']:.6g}")
    warnings = _identification_limits(plant, W, checks)
    gen = series(fdf_generator(plant, L0, np.eye(m)), R)
    names = tuple(f"fhat_{f.name}" for f in plant.additive_faults)
    if len(names) != kf:
        names = tuple(f"r{i + 1}" for i in range(kf))
    est = {f.name: i for i, f in enumerate(plant.additive_faults)} if len(plant.additive_faults) == kf else None
    rg = ResidualGenerator(gen, METHOD, opts, names, {"L0": L0, "W": W, "R_A": Af, "R_B": Bfl, "R_C": Cf, "R_D": Dfl},
                           estimates=est)
    notes = ["r estimates W f: R minimises ‖[W − RḠ_f, RḠ_d]‖∞ (Ding 2008, Sec. 7.6, reference-model form)"
             if gamma is None else "R minimises ‖W − RḠ_f‖∞ s.t. ‖RḠ_d‖∞ < γ (7.152), common Lyapunov matrix "
             "(conservative)", "full-order H∞ filter LMI with P = [[Y, Q], [Q, Q]] (not in the book)"]
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


def _brl(A0, C, variables, gv, Bin, Din, Zin, numeric: bool):
    """The bounded-real-lemma matrix (Ding 2008, Lemma 7.8) of the filter error system for the input (Bin, Din)
    with reference Zin, in the variables (Y, Q, Â, B̂, C_r, D_r) of P = [[Y, Q], [Q, Q]]; numbers or cvxpy."""
    import cvxpy as cp

    Yv, Qv, Ahv, Bhv, Crv, Drv = variables
    blk = np.block if numeric else cp.bmat
    k, kf = Bin.shape[1], Zin.shape[0]
    PA = [[Yv @ A0 + Bhv @ C, Ahv], [Qv @ A0 + Bhv @ C, Ahv]]
    PB = [[Yv @ Bin + Bhv @ Din], [Qv @ Bin + Bhv @ Din]]
    Ccl = [-Drv @ C, -Crv]
    Dcl = Zin - Drv @ Din
    if numeric:
        PAm, PBm, Cclm = np.block(PA), np.block(PB), np.hstack(Ccl)
    else:
        PAm, PBm, Cclm = cp.bmat(PA), cp.bmat(PB), cp.hstack(Ccl)
    return blk([[PAm + PAm.T, PBm, Cclm.T], [PBm.T, -gv * np.eye(k), Dcl.T], [Cclm, Dcl, -gv * np.eye(kf)]])


def _filter_lmi(A0, C, dist, fault, W, gamma, opts: dict) -> dict:
    """The full-order H∞ filter R of (7.152)/(7.153) by the LMI (stage 1: least bound; stage 2: the best
    conditioned filter within ``relax`` of it). Returns the filter (A, B, C, D), Q, the bounds and the solve."""
    import cvxpy as cp

    from fdi_cli.numerics.lmi import solve, sym, verify_definite

    (Bd, Dd), (Bf, Df_) = dist, fault
    n, m, kd, kf = A0.shape[0], C.shape[0], Bd.shape[1], W.shape[0]
    Bw, Dw = np.hstack([Bd, Bf]), np.hstack([Dd, Df_])
    Wz = np.hstack([np.zeros((kf, kd)), W])
    Y = cp.Variable((n, n), symmetric=True)
    Q = cp.Variable((n, n), symmetric=True)
    Ah = cp.Variable((n, n))
    Bh = cp.Variable((n, m))
    Cr = cp.Variable((kf, n))
    Dr = cp.Variable((kf, m))
    g = cp.Variable()

    def brl(Yv, Qv, Ahv, Bhv, Crv, Drv, gv, Bin, Din, Zin, numeric):
        return _brl(A0, C, (Yv, Qv, Ahv, Bhv, Crv, Drv), gv, Bin, Din, Zin, numeric)

    cons = [Q >> defaults["lmi_margin"] * np.eye(n), sym(Y - Q) >> defaults["lmi_margin"] * np.eye(n)]
    if gamma is None:
        N1 = brl(Y, Q, Ah, Bh, Cr, Dr, g, Bw, Dw, Wz, False)
        cons.append(sym(N1) << -defaults["lmi_margin"] * np.eye(N1.shape[0]))
        blocks = [("joint", Bw, Dw, Wz, None)]
    else:
        Nf = brl(Y, Q, Ah, Bh, Cr, Dr, g, Bf, Df_, W, False)
        Nd = brl(Y, Q, Ah, Bh, Cr, Dr, float(gamma), Bd, Dd, np.zeros((kf, kd)), False)
        cons += [sym(Nf) << -defaults["lmi_margin"] * np.eye(Nf.shape[0]), sym(Nd) << -defaults["lmi_margin"] * np.eye(Nd.shape[0])]
        blocks = [("fault", Bf, Df_, W, None), ("disturbance", Bd, Dd, np.zeros((kf, kd)), float(gamma))]
    cons += [Y << 1e8 * np.eye(n)]

    def verify():
        vals = [(np.asarray(v.value, float)) for v in (Y, Q, Ah, Bh, Cr, Dr)]
        vals[0], vals[1] = (vals[0] + vals[0].T) / 2, (vals[1] + vals[1].T) / 2
        out = {"Q": verify_definite(vals[1], "OFIP LMI: Q ≻ 0", +1),
               "Y_minus_Q": verify_definite(vals[0] - vals[1], "OFIP LMI: Y − Q ≻ 0", +1)}
        for name, Bin, Din, Zin, gfix in blocks:
            Nv = brl(*vals, float(g.value) if gfix is None else gfix, Bin, Din, Zin, True)
            out[name] = verify_definite(Nv, f"OFIP BRL ({name})", -1, scale=max(1.0, float(np.linalg.norm(Nv, 2))))
        return out

    what = "H∞ fault identification LMI (Ding 2008, Sec. 7.6; BRL Lemma 7.8)"
    try:
        res = solve(cp.Minimize(g), cons, what=what, verify=verify)
    except NumericsError as exc:
        if gamma is not None:
            raise MethodNotApplicable(METHOD, f"no R with ‖RḠ_d‖∞ < γ = {gamma:g} found by the LMI ({exc})") from None
        raise
    # stage 2 (conditioning): at γ ≤ (1 + relax)·γ*, maximise the slack t of every LMI; the stage-1 optimum
    # lies on the boundary and typically gives a filter with very fast poles (ill-conditioned Q)
    gstar = float(g.value)
    t = cp.Variable()
    relax = float(opts.get("relax", 1e-2) or 1e-2)
    cons2 = [Q >> t * np.eye(n), sym(Y - Q) >> t * np.eye(n), Y << 1e4 * np.eye(n), t <= 1.0,
             g <= gstar * (1 + relax) + 1e-9]
    for _name, Bin, Din, Zin, gfix in blocks:
        N = brl(Y, Q, Ah, Bh, Cr, Dr, g if gfix is None else gfix, Bin, Din, Zin, False)
        cons2.append(sym(N) << -t * np.eye(N.shape[0]))
    try:
        res = solve(cp.Maximize(t), cons2, what=what + " (conditioning stage)", verify=verify)
        if float(t.value) <= 0:
            raise NumericsError("no positive slack")
    except NumericsError:
        res = solve(cp.Minimize(g), cons, what=what, verify=verify)
    Qv = (np.asarray(Q.value) + np.asarray(Q.value).T) / 2
    return {"Q": Qv, "A": np.linalg.solve(Qv, np.asarray(Ah.value)), "B": np.linalg.solve(Qv, np.asarray(Bh.value)),
            "C": np.asarray(Cr.value, float), "D": np.asarray(Dr.value, float), "bound": float(g.value),
            "optimum": gstar, "relax": relax, "result": res}


def _identification_limits(plant, W, checks: dict) -> list[str]:
    """The limitation (7.154)–(7.155): closed-RHP zeros of Ḡ_f (the fault model's invariant zeros; ∞ if F_f lacks
    full column rank) bound ‖W − RḠ_f‖∞ from below; recorded in ``checks``, returned as warnings."""
    from fdi_cli.numerics.zeros import invariant_zeros

    n, kf = plant.n, plant.kf
    z = invariant_zeros(plant.A, plant.Ef, plant.C, plant.Ff) if n else np.zeros(0)
    rhp = z[unstable_mask(z, False, zeros=True)]
    checks["rhp_zeros_Gf"] = [[float(v.real), float(v.imag)] for v in rhp]
    warnings = []
    ffr = np.linalg.matrix_rank(plant.Ff) if plant.Ff.size else 0
    if ffr < kf:
        warnings.append(f"{METHOD}: F_f lacks full column rank: Ḡ_f has zeros at s = ∞, so ‖W − RḠ_f‖∞ ≥ σ of W in "
                        "those directions (Ding 2008, (7.154)–(7.155)); a frequency-dependent W would be needed")
    if rhp.size and kf == 1:
        bound = float(abs(W[0, 0]))
        checks["lower_bound_7_154"] = bound
        warnings.append(f"{METHOD}: Ḡ_f has RHP zeros {np.round(rhp, 4).tolist()}: min ‖W − RḠ_f‖∞ ≥ |W(s₀)| = "
                        f"{bound:.4g} (7.154); with W = I, R = 0 is optimal (7.155)")
    return warnings


METHODS = [Method(
    name=METHOD,
    section="Ding 2008, Sec. 7.6, (7.152)–(7.155)",
    summary="H∞ optimal fault identification: R minimising ‖[W − RḠ_f, RḠ_d]‖∞ (full-order H∞ filter LMI)",
    options=OPTIONS,
    conditions="continuous time, faults declared, (C, A) detectable; W = I is futile if Ḡ_f has RHP/∞ zeros (7.154)",
    applies=_defect,
    design=design_hinf_fi,
    priority=1,
    aliases=("hinf_fi",),
)]
