"""The augmented reference-model error system of Ding 2008, Sec. 8.3 ((8.26)–(8.27)), affine in (L, V), per vertex
of the declared loop (open, or closed by the controller, Sec. 3.6), and the scaled data of its LMIs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fdi_cli.design.robust.budget import SOLVE_BUDGET, deadline_of
from fdi_cli.design.robust.conditions import _solvers
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.numerics.defaults import defaults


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
        from fdi_cli.analysis.brl import bmat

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
    """Scaled data of the reference-model LMIs (used by the designs and by bench/lmi_uncertain.py); the refinement
    ends after ``solve_budget`` LMI solves (option) or, as a wall-clock safety cap, at ``deadline``
    (time.monotonic), by default ``time_limit`` seconds from now."""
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
           "deadline": deadline_of(opts) if deadline is None else deadline, "expired": False,
           "solve_budget": int(opts.get("solve_budget", SOLVE_BUDGET)), "budget_spent": False,
           "solves": 0, "costs": {}, "solve_times": []}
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


def _vertex_error_gains(plant, Lopt, Vopt, L, V, loops) -> list[float]:
    from fdi_cli.numerics.norms import hinf_norm

    ts = plant.ts if plant.discrete else None
    return [hinf_norm(RefModelData(plant, Lopt, Vopt, loop=lv).system(L, V, ts)) for lv in loops]
