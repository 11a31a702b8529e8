"""The simulated installation: plant, optional controller, residual generator, as one discrete
state space from the exogenous inputs to [y; u; r].

Exogenous inputs E = [u (open loop) or w (reference, closed loop); d; f; w_noise; v]. In closed
loop the controller (Ding 2008, Sec. 3.6, eq. 3.45) sees the *faulty, noisy* measurement, and the
generator sees the u the controller produced, as in a real installation. The algebraic loop through
D·D_c is solved exactly (requires I − D_c S D regular).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.model.plant import zoh
from fdi_cli.numerics.statespace import SS


@dataclass(frozen=True)
class Assembly:
    system: SS  # discrete, E -> [y; u; r]
    inputs: dict  # group -> slice of E
    outputs: dict  # "y", "u", "r" -> slice of outputs


def loop_system(plant, controller) -> tuple[SS, dict]:
    """Plant (+ controller) from E to [y; u], in the plant's domain."""
    n, m, ku, kd, kf = plant.n, plant.m, plant.ku, plant.kd, plant.kf
    Bw = plant.Bw if plant.Bw is not None else np.zeros((n, 0))
    q = Bw.shape[1]
    ts = plant.ts if plant.discrete else None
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
        nc, nw = K.A.shape[0], K.nw
        S = np.eye(m)[list(K.measured)]
        sizes = {"ref": nw, "d": kd, "f": kf, "w": q, "v": m}
        ne = nw + kd + kf + q + m
        # y = C x + D u + Ye_open E ; u = Cc xc + Dc S y + Dw wref
        Ye_open = np.hstack([np.zeros((m, nw)), plant.Fd, plant.Ff, np.zeros((m, q)), np.eye(m)])
        Mloop = np.eye(ku) - K.D @ S @ plant.D
        if np.linalg.cond(Mloop) > 1e12:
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


def discretise(sys: SS, ts: float) -> SS:
    """ZOH of all inputs (exact for piecewise-constant exogenous signals)."""
    if sys.discrete:
        return sys
    Ad, Bd = zoh(sys.A, sys.B, ts)
    return SS(Ad, Bd, sys.C, sys.D, ts)


def assemble(plant, controller, generator: SS) -> Assembly:
    """E → [y; u; r] in discrete time at the plant's (or the sampled generator's) ts."""
    loop, slices = loop_system(plant, controller)
    m, ku = plant.m, plant.ku
    if generator.discrete and not loop.discrete:
        loop = discretise(loop, generator.ts)
    if loop.discrete != generator.discrete:
        raise ValueError("generator and plant are in different time domains")  # programming error: the generator is designed for this plant
    # generator input is [u; y] = rows (m:m+ku) then (0:m) of the loop output
    sel = np.vstack([np.eye(m + ku)[m:], np.eye(m + ku)[:m]])
    g = generator
    Gin = SS(loop.A, loop.B, sel @ loop.C, sel @ loop.D, loop.ts)
    nl, ng = loop.n, g.n
    A = np.block([[loop.A, np.zeros((nl, ng))], [g.B @ Gin.C, g.A]])
    B = np.vstack([loop.B, g.B @ Gin.D])
    C = np.block([[loop.C, np.zeros((m + ku, ng))], [g.D @ Gin.C, g.C]])
    D = np.vstack([loop.D, g.D @ Gin.D])
    full = SS(A, B, C, D, loop.ts)
    if not full.discrete:
        full = discretise(full, plant.ts)
    nr = g.n_outputs
    outputs = {"y": slice(0, m), "u": slice(m, m + ku), "r": slice(m + ku, m + ku + nr)}
    return Assembly(full, slices, outputs)
