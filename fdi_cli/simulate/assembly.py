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

from fdi_cli.model.loop import close_loop
from fdi_cli.numerics.statespace import SS


@dataclass(frozen=True)
class Assembly:
    system: SS  # discrete, E -> [y; u; r]
    inputs: dict  # group -> slice of E
    outputs: dict  # "y", "u", "r" -> slice of outputs


def loop_system(plant, controller) -> tuple[SS, dict]:
    """Plant (+ controller) from E to [y; u], in the plant's domain (:func:`fdi_cli.model.loop.close_loop`)."""
    return close_loop(plant, controller)


def discretise(sys: SS, ts: float) -> SS:
    """ZOH of all inputs (exact for piecewise-constant exogenous signals)."""
    return sys.c2d(ts)


def assemble(plant, controller, generator: SS) -> Assembly:
    """E → [y; u; r] in discrete time at the plant's (or the sampled generator's) ts."""
    loop, slices = loop_system(plant, controller)
    m, ku = plant.m, plant.ku
    loop = loop.in_domain(generator.domain)
    # generator input is [u; y] = rows (m:m+ku) then (0:m) of the loop output
    sel = np.vstack([np.eye(m + ku)[m:], np.eye(m + ku)[:m]])
    g = generator
    Gin = SS(loop.A, loop.B, sel @ loop.C, sel @ loop.D, loop.ts)
    nl, ng = loop.n, g.n
    A = np.block([[loop.A, np.zeros((nl, ng))], [g.B @ Gin.C, g.A]])
    B = np.vstack([loop.B, g.B @ Gin.D])
    C = np.block([[loop.C, np.zeros((m + ku, ng))], [g.D @ Gin.C, g.C]])
    D = np.vstack([loop.D, g.D @ Gin.D])
    full = SS(A, B, C, D, loop.ts).c2d(plant.ts)
    nr = g.n_outputs
    outputs = {"y": slice(0, m), "u": slice(m, m + ku), "r": slice(m + ku, m + ku + nr)}
    return Assembly(full, slices, outputs)
