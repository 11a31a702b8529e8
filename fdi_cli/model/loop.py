"""The control loop a residual generator works in (Ding 2008, Sec. 3.6, eq. (3.45)).

In closed loop the plant state is driven by the controller: the generator still reads the plant's
[u; y] (u is the controller's output), but the plant state x that the model uncertainty multiplies
(ΔA x + ΔB u, Sec. 8.1) moves with the closed-loop dynamics. :func:`close_loop` forms plant +
controller from the exogenous inputs [w (reference; u in open loop); d; f; w_noise; v] to [y; u]
(the simulated installation of :mod:`fdi_cli.simulate.assembly` uses it), :func:`loop_vertex` the
blocks the robust designs of Ch. 8 need at one plant of the uncertainty, and
:func:`compose_generator` the loop with a generator [u; y] → r.

The controller is read from ``plant.meta["controller"]`` (the spec key ``controller``; an object with
A, B, C, D, Bw, Dw, measured in the form u = C x_c + D y_m + Dw w, x_c' = A x_c + B y_m + Bw w).
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.statespace import SS

#: condition number of I − D_c S D above which the algebraic loop through the feedthrough is ill-posed
ALGEBRAIC_LOOP_COND = 1e12


def controller_of(plant):
    """The declared controller (``plant.meta["controller"]``), or None for an open loop."""
    return (getattr(plant, "meta", None) or {}).get("controller")


def close_loop(plant, controller) -> tuple[SS, dict]:
    """Plant (+ controller) from E = [ref; d; f; w; v] to [y; u], in the plant's domain; ``ref`` is u in open
    loop and the controller's reference w in closed loop. Returns (system, slices of E)."""
    n, m, ku, kd, kf = plant.n, plant.m, plant.ku, plant.kd, plant.kf
    Bw = plant.Bw if plant.Bw is not None else np.zeros((n, 0))
    q = Bw.shape[1]
    ts = plant.time_domain.ts
    if controller is None:
        nr = ku
        sizes = {"ref": nr, "d": kd, "f": kf, "w": q, "v": m}
        A = plant.A
        B = np.hstack([plant.B, plant.Ed, plant.Ef, Bw, np.zeros((n, m))])
        Cy = plant.C
        Dy = np.hstack([plant.D, plant.Fd, plant.Ff, np.zeros((m, q)), np.eye(m)])
        Cu = np.zeros((ku, n))
        Du = np.hstack([np.eye(ku), np.zeros((ku, kd + kf + q + m))])
    else:
        K = controller
        nc, nw = K.A.shape[0], K.Dw.shape[1]
        S = np.eye(m)[list(K.measured)]
        sizes = {"ref": nw, "d": kd, "f": kf, "w": q, "v": m}
        ne = nw + kd + kf + q + m
        # y = C x + D u + Ye_open E ; u = Cc xc + Dc S y + Dw wref
        Ye_open = np.hstack([np.zeros((m, nw)), plant.Fd, plant.Ff, np.zeros((m, q)), np.eye(m)])
        Mloop = np.eye(ku) - K.D @ S @ plant.D
        if np.linalg.cond(Mloop) > ALGEBRAIC_LOOP_COND:
            raise NumericsError("closed loop is ill-posed: I − D_c D is singular (algebraic loop)")
        Mi = np.linalg.inv(Mloop)
        Ux = Mi @ np.hstack([K.D @ S @ plant.C, K.C])  # u = Ux X + Ue E
        Ue = Mi @ (K.D @ S @ Ye_open + np.hstack([K.Dw, np.zeros((ku, ne - nw))]))
        Cy = np.hstack([plant.C, np.zeros((m, nc))]) + plant.D @ Ux
        Dy = Ye_open + plant.D @ Ue
        Bopen = np.hstack([np.zeros((n, nw)), plant.Ed, plant.Ef, Bw, np.zeros((n, m))])
        A = np.block([[plant.A, np.zeros((n, nc))], [np.zeros((nc, n)), K.A]])
        A = A + np.vstack([plant.B @ Ux, K.B @ S @ Cy])
        B = np.vstack([Bopen + plant.B @ Ue, K.B @ S @ Dy + np.hstack([K.Bw, np.zeros((nc, ne - nw))])])
        Cu, Du = Ux, Ue
    C = np.vstack([Cy, Cu])
    D = np.vstack([Dy, Du])
    slices, col = {}, 0
    for key, k in sizes.items():
        slices[key] = slice(col, col + k)
        col += k
    return SS(A, B, C, D, ts), slices


def loop_vertex(vertex, nominal, controller) -> dict:
    """Blocks of one plant of the uncertainty (``vertex``) in its loop, for the FDF error e = x − x̂ of an
    observer built on the ``nominal`` plant (Sec. 8.1 with the loop of Sec. 3.6).

    With the loop state x_l ([x] open loop, [x; x_c] closed loop) and ē = [ref; d; f]:
    x_l' = A x_l + B ē, the plant state x = X x_l, u = Ux x_l + Ue ē, and the error dynamics

        e' = A_nom e + Ax x_l + Be ē − L (C_nom e + Cx x_l + De ē),   y − ŷ = C_nom e + Cx x_l + De ē

    with Ax = ΔA X + ΔB Ux, Be = ΔB Ue + [0, E_d,i, E_f], Cx = ΔC X + ΔD Ux, De = ΔD Ue + [0, F_d,i, F_f]
    (Δ = vertex − nominal). In open loop X = I, Ux = 0, Ue = [I 0 0]: the blocks of (8.26)–(8.27).
    Every block is affine in the vertex matrices when the loop is (:func:`loop_affinity_defect`)."""
    sys, sl = close_loop(vertex, controller)
    m, n = vertex.m, vertex.n
    cols = np.r_[sl["ref"], sl["d"], sl["f"]]
    nl = sys.n
    X = np.eye(n, nl)
    Ux, Ue = sys.C[m:], sys.D[m:][:, cols]
    dA, dB, dC, dD = (getattr(vertex, k) - getattr(nominal, k) for k in ("A", "B", "C", "D"))
    kr = sl["ref"].stop
    Ed0 = np.hstack([np.zeros((n, kr)), vertex.Ed, vertex.Ef])
    Fd0 = np.hstack([np.zeros((m, kr)), vertex.Fd, vertex.Ff])
    return {"A": sys.A, "B": sys.B[:, cols], "X": X, "Ux": Ux, "Ue": Ue,
            "Ax": dA @ X + dB @ Ux, "Be": dB @ Ue + Ed0, "Cx": dC @ X + dD @ Ux, "De": dD @ Ue + Fd0}


def combine_vertices(blocks: list[dict], weights) -> dict:
    """Σ w_i blocks_i (the loop blocks at a point of the hull of the vertex loops)."""
    return {k: sum(w * b[k] for w, b in zip(weights, blocks)) for k in blocks[0]}


def loop_affinity_defect(vertices: list, nominal, controller, rtol: float = 1e-9) -> float:
    """Relative distance between the loop at the midpoint of two vertices and the mean of their loops, the
    largest over all pairs: 0 when the closed loop is affine in the uncertain matrices (an open loop; or the
    loop products B·C, D·C of ΔB with ΔC absent), so that the hull of the vertex loops is the loop of the hull."""
    if controller is None or len(vertices) < 2:
        return 0.0
    from dataclasses import replace

    keys = ("A", "B", "C", "D", "Ed", "Fd")
    blocks = [loop_vertex(v, nominal, controller) for v in vertices]
    worst = 0.0
    for i in range(len(vertices)):
        for j in range(i + 1, len(vertices)):
            mid = replace(nominal, **{k: (getattr(vertices[i], k) + getattr(vertices[j], k)) / 2 for k in keys})
            bm = loop_vertex(mid, nominal, controller)
            avg = combine_vertices([blocks[i], blocks[j]], [0.5, 0.5])
            for k in ("A", "B", "Ax", "Be", "Cx", "De"):
                scale = max(1.0, float(np.max(np.abs(avg[k]))) if avg[k].size else 1.0)
                if bm[k].size:
                    worst = max(worst, float(np.max(np.abs(bm[k] - avg[k]))) / scale)
    return worst if worst > rtol else 0.0


def normbounded_loop(plant, E, F, G, H, J, controller) -> dict:
    """A norm-bounded Δ (Ding 2008 (8.12)) in the loop: φ = Δ z enters the plant state by E and y by F,
    z = G x + H u + J d (the normalised factors). With the loop state x_l and ē = [ref; d; f] of
    :func:`loop_vertex`: x_l' = … + Ex φ and z = Gz x_l + Hz ē + Dzφ φ. Returns {Ex, Gz, Hz, Dzphi};
    Dzφ = H·(u's dependence on φ) is 0 in open loop; when it is not, the loop of the LFT has a direct path
    and the Lemma 8.1 forms here do not apply (the callers refuse)."""
    from dataclasses import replace

    q, p, m = E.shape[1], G.shape[0], plant.m
    pe = replace(plant, Ed=np.hstack([E, plant.Ed]), Fd=np.hstack([F, plant.Fd]))
    sys, sl = close_loop(pe, controller)
    d0 = sl["d"].start
    phi = np.arange(d0, d0 + q)
    cols = np.r_[sl["ref"], d0 + q:sl["d"].stop, sl["f"]]
    Ux, Uphi, Ue = sys.C[m:], sys.D[m:][:, phi], sys.D[m:][:, cols]
    kr = sl["ref"].stop
    Jx = np.hstack([np.zeros((p, kr)), J, np.zeros((p, plant.kf))])
    return {"Ex": sys.B[:, phi], "Gz": G @ np.eye(plant.n, sys.n) + H @ Ux, "Hz": H @ Ue + Jx, "Dzphi": H @ Uphi}


def compose_generator(vertex, controller, gen: SS) -> tuple[SS, dict]:
    """The loop of ``vertex`` with the generator [u; y] → r: from E = [ref; d; f; w; v] to r, in the
    generator's domain (the loop is ZOH-sampled for a sampled generator). Returns (system, slices of E)."""
    loop, sl = close_loop(vertex, controller)
    loop = loop.in_domain(gen.domain)
    m, ku = vertex.m, vertex.ku
    sel = np.vstack([np.eye(m + ku)[m:], np.eye(m + ku)[:m]])  # [u; y]
    Cin, Din = sel @ loop.C, sel @ loop.D
    nl, ng = loop.n, gen.n
    A = np.block([[loop.A, np.zeros((nl, ng))], [gen.B @ Cin, gen.A]])
    B = np.vstack([loop.B, gen.B @ Din])
    C = np.hstack([gen.D @ Cin, gen.C])
    return SS(A, B, C, gen.D @ Din, loop.ts), sl


__all__ = ["close_loop", "combine_vertices", "compose_generator", "controller_of", "loop_affinity_defect",
           "loop_vertex", "normbounded_loop"]
