"""The full-order H∞ filter LMI of the optimal fault identification problem (Ding 2008, (14.26); bounded-real
lemma, Lemma 7.8), used by ``fid-optimal`` (:mod:`fdi_cli.design.identification.optimal`).

For a generalised plant [z; y] = G [d; f] in continuous time (a discrete plant's bilinear image), a filter
R: y → f̂ of the plant's order with ‖z − f̂‖∞ < γ exists iff the LMI in Y, Q, Â, B̂, Ĉ, D̂ with the Lyapunov matrix
P = [[Y, Q], [Q, Q]] holds; then R = (Q⁻¹Â, Q⁻¹B̂, Ĉ, D̂). Solved by :mod:`fdi_cli.numerics.lmi` (Clarabel, SCS),
every solution re-verified; :func:`conditioned_coordinates` gives the same problem in well-scaled coordinates.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS

YMAX = (1e8, 1e4)  # bounds on Y tried in turn (the bilinear image of a DT plant may need the tighter one)


def conditioned_coordinates(A, B, C):
    """Internally balanced (or else diagonally balanced), time-scaled coordinates of a stable generalised plant:
    (Â, B̂, Ĉ) = (T⁻¹AT/α, T⁻¹B/√α, CT/√α), α the geometric mean of |λ(A)|, so that p = α p̂ keeps every H∞ norm.

    The filter LMI's data depend on the state coordinates and the time scale, its solution set does not: a
    non-normal realisation (‖A‖ ≫ |λ(A)|, as the bilinear image of a lightly damped discrete plant) or slow poles
    make Y, Q span many decades and the solvers fail or return filters that miss the bound.

    Parameters
    ----------
    A, B, C : ndarray
        A stable continuous-time realisation (the design domain).

    Returns
    -------
    tuple
        (Â, B̂, Ĉ, α); a filter (A_R, B_R, C_R, D_R) found for them is (α A_R, √α B_R, √α C_R, D_R) for (A, B, C).
    """
    from fdi_cli.numerics.balancing import gramian_balance, system_balance

    Ab, Bb, Cb = gramian_balance(A, B, C, False)
    if Ab is A:
        Ab, Bb, Cb, _ = system_balance(A, B, C)
    lam = np.abs(np.linalg.eigvals(Ab)) if Ab.size else np.ones(1)
    alpha = float(np.exp(np.mean(np.log(lam)))) if np.all(lam > 0) else 1.0
    return Ab / alpha, Bb / np.sqrt(alpha), Cb / np.sqrt(alpha), alpha


def hinf_filter_lmi(Gc: SS, kf: int, gstar, relax: float):
    """The full-order H∞ filter LMI (bounded-real lemma, Lemma 7.8, P = [[Y, Q], [Q, Q]]) of the generalised plant
    Gc = [z; y] (continuous time, first kf outputs z): min γ (skipped when the optimum ``gstar`` is known), then
    the most interior point with γ ≤ γ*(1 + relax).

    Parameters
    ----------
    Gc : SS
        Inputs [d; f], outputs [z; y].
    kf : int
        Number of z outputs.
    gstar : float or None
        The optimum when known in closed form (:func:`fdi_cli.design.identification.optimal.constant_weight_optimum`).
    relax : float
        Relative slack of the conditioning stage.

    Returns
    -------
    tuple
        (R: SS y → f̂, γ*, the certified bound γ).

    Raises
    ------
    NumericsError
        If no solver returns a verified solution or the filter is not stable.
    """
    import cvxpy as cp

    from fdi_cli.numerics.lmi import solve, sym, verify_definite

    Aa, Ba, Cz, Ca, Dz, Da = Gc.A, Gc.B, Gc.C[:kf], Gc.C[kf:], Gc.D[:kf], Gc.D[kf:]
    N, m, k = Aa.shape[0], Ca.shape[0], Ba.shape[1]
    Y, Qv = cp.Variable((N, N), symmetric=True), cp.Variable((N, N), symmetric=True)
    Ah, Bh = cp.Variable((N, N)), cp.Variable((N, m))
    Cr, Dr = cp.Variable((kf, N)), cp.Variable((kf, m))
    g = cp.Variable()

    def brl(Yv, Qx, Ahv, Bhv, Crv, Drv, gv, numeric):
        bm = np.block if numeric else cp.bmat
        PA = bm([[Yv @ Aa + Bhv @ Ca, Ahv], [Qx @ Aa + Bhv @ Ca, Ahv]])
        PB = bm([[Yv @ Ba + Bhv @ Da], [Qx @ Ba + Bhv @ Da]])
        Cc = (np.hstack if numeric else cp.hstack)([Cz - Drv @ Ca, -Crv])
        Dc = Dz - Drv @ Da
        return bm([[PA + PA.T, PB, Cc.T], [PB.T, -gv * np.eye(k), Dc.T], [Cc, Dc, -gv * np.eye(kf)]])

    def cons_of(t, extra):
        M = brl(Y, Qv, Ah, Bh, Cr, Dr, g, False)
        return [Qv >> t * np.eye(N), sym(Y - Qv) >> t * np.eye(N), sym(M) << -t * np.eye(M.shape[0])] + extra

    def verify():
        vals = [np.asarray(v.value, float) for v in (Y, Qv, Ah, Bh, Cr, Dr)]
        vals[0], vals[1] = (vals[0] + vals[0].T) / 2, (vals[1] + vals[1].T) / 2
        Mv = brl(*vals, float(g.value), True)
        return {"Q": verify_definite(vals[1], "fid-optimal LMI: Q ≻ 0"),
                "Y_minus_Q": verify_definite(vals[0] - vals[1], "fid-optimal LMI: Y − Q ≻ 0"),
                "brl": verify_definite(Mv, "fid-optimal BRL", -1, scale=max(1.0, float(np.linalg.norm(Mv, 2))))}

    what = "fid-optimal H∞ filter LMI (Ding 2008, (14.26); BRL Lemma 7.8)"

    def stage_one():
        for i, ymax in enumerate(YMAX):
            try:
                return solve(cp.Minimize(g), cons_of(defaults["lmi_margin"], [Y << ymax * np.eye(N), g >= 0]), what=what,
                             verify=verify)
            except NumericsError:
                if i == len(YMAX) - 1:
                    raise

    if gstar is None:
        stage_one()
        gstar = float(g.value)
    t = cp.Variable()
    try:
        solve(cp.Maximize(t), cons_of(t, [Y << 1e4 * np.eye(N), t <= 1.0, g <= gstar * (1 + relax) + 1e-7]),
              what=what + " (conditioning stage)", verify=verify)
        if float(t.value) <= 0:
            raise NumericsError("no slack")
    except NumericsError:
        stage_one()
    Qn = (np.asarray(Qv.value) + np.asarray(Qv.value).T) / 2
    Af, Bfl = np.linalg.solve(Qn, np.asarray(Ah.value)), np.linalg.solve(Qn, np.asarray(Bh.value))
    R = SS(Af, Bfl, np.asarray(Cr.value, float), np.asarray(Dr.value, float))
    if not R.is_stable():
        raise NumericsError("fid-optimal: the filter R is not stable")
    return R, gstar, float(g.value)
