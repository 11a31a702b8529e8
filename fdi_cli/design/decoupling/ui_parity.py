"""Unknown-input parity relation (Ding 2008, Sec. 6.6, Alg. 6.13).

    r(k) = v_s ( y_s(k) − H_u,s u_s(k) ) = v_s H_f,s f_s(k),     v_s [H_o,s H_d,s] = 0,  v_s H_f,s ≠ 0

Discrete time (continuous plants are sampled with ``plant.ts``, ZOH). The relation is realised as the
s-step dead-beat diagnostic observer (g = 0), whose residual equals the parity residual sample by
sample (Ding 2008, eqs. 5.104–5.105); ``poles`` gives the recursive DO form of Thm 5.12 instead.
The parity vectors and v_s H_u,s are reported in ``matrices``.
"""

from __future__ import annotations

from fdi_cli.design.base import DesignResult
from fdi_cli.design.common import DECOUPLE_FIELD
from fdi_cli.design.observer_parity.observers import (
    EXCLUSIVE,
    NUMERIC_FIELDS,
    POLE_FIELDS,
    SELECTION_FIELDS,
    order_field,
)
from fdi_cli.design.registry import WRITING_FREE, Method
from fdi_cli.spec.schema import Map

OPTIONS = Map({
    "order": order_field("parity order s: a number, 'min' (smallest s with (6.12)) or 'auto' (smallest s at which "
                         "every decouplable fault is seen)"),
    **DECOUPLE_FIELD, **POLE_FIELDS, **SELECTION_FIELDS, **NUMERIC_FIELDS,
}, exclusive=EXCLUSIVE)


def design_ui_parity(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 6.13 on the sampled plant (dead-beat realisation by default)."""
    from fdi_cli.design.observer_parity.observers import parity_observer_design
    from fdi_cli.numerics.parity import markov_toeplitz

    opts = dict(opts)
    if opts.get("poles") is None:
        opts["deadbeat"] = True
    res = parity_observer_design(plant, opts, "ui-parity", decouple=True, sampled=True)
    pd = plant.c2d(plant.ts)  # ZOH-sampled; a discrete plant is returned as it is
    s = res.checks["order_s"]
    Hu = markov_toeplitz(pd.A, pd.B, pd.C, pd.D, s)
    V = res.generator.matrices["parity_vectors"]
    res.generator.matrices["H_us"] = Hu
    res.generator.matrices["vs_Hus"] = V @ Hu
    return res


def _applies(plant):
    from fdi_cli.design.common import decoupling_exists

    if not plant.discrete and plant.ts is None:
        return "a continuous plant needs plant.ts (sampling time) for the parity relation"
    return decoupling_exists(plant)


METHODS = [Method(
    name="ui-parity",
    invariance=f"{WRITING_FREE}: as uido (parity vectors chosen with each output scaled by 1/sqrt(R_ii))",
    section="Ding 2008, Sec. 6.6, Alg. 6.13",
    summary="decoupled parity relation r = v_s(y_s − H_u,s u_s), v_s[H_o H_d] = 0 (dead-beat observer form)",
    options=OPTIONS,
    conditions="plant.ts given (continuous plants are sampled); k_d > 0 and the PUIDP solvable for the sampled "
               "plant (parity test 6.12)",
    applies=_applies,
    design=design_ui_parity,
    priority=1,
)]
