"""Helpers shared by the design families: the disturbances a decoupling design selects, the pole-placement
error, the existence test of perfect unknown-input decoupling (Ding 2008, Thm 6.2) and the nominal reference
model of the robust designs (Ding 2008, Sec. 8.3, (8.21)/(8.23))."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.spec.schema import F, List, Str


def reference_model(plant, opts) -> tuple[np.ndarray, np.ndarray, str]:
    """(L_opt, V_opt) of the nominal unified solution (reference model (8.21)/(8.23)); with ``reference: auto``
    the regularised unified_general (Sec. 7.11) when the unified solution does not apply or its Riccati
    equation has no stabilising solution."""
    from fdi_cli.design.optimal.unified import design_unified, design_unified_general, unified_defect

    ref = opts.get("reference", "auto")
    auto = ref == "auto"
    if auto:
        ref = "unified" if unified_defect(plant) is None else "unified_general"
    res = None
    if ref == "unified":
        try:
            res = design_unified(plant, {})
        except (MethodNotApplicable, NumericsError):
            if not auto:
                raise
            ref = "unified_general"  # e.g. no stabilising solution of the Riccati equation (7.294)
    if res is None:
        res = design_unified_general(plant, {"delta": opts.get("delta", 0.01)})
    return res.generator.matrices["L"], res.generator.matrices["V"], ref


def selected_disturbances(plant, names, method):
    """Columns of E_d/F_d to decouple: the declared disturbance groups or single channels
    (``group[i]``) named in ``decouple`` (all by default)."""
    if names is None:
        return plant, list(range(plant.kd))
    cols = []
    known = {}
    for g in plant.disturbances:
        known[g.name] = list(g.cols)
        for ch, c in zip(g.channels, g.cols):
            known[ch] = [c]
    for nm in names:
        if nm not in known:
            raise MethodNotApplicable(method, f"option decouple names {nm!r}, which is not a declared "
                                      f"disturbance or channel ({', '.join(known) or 'none declared'})")
        cols.extend(known[nm])
    return plant, sorted(set(cols))


def decoupled_columns(plant, opts: dict, method: str, alternatives: list[str]) -> list[int]:
    """The E_d/F_d columns a perfect-decoupling design decouples (option ``decouple``, all by default), after the
    existence test of the PUIDP (Ding 2008, Thm 6.2).

    Parameters
    ----------
    plant : Plant
    opts : dict
        The method's options (``decouple``: disturbance groups or channels).
    method : str
        Method name for the refusal.
    alternatives : list of str
        Methods suggested when the test fails.

    Returns
    -------
    list of int
        Column indices into E_d / F_d.

    Raises
    ------
    MethodNotApplicable
        When :func:`decoupling_exists` names a failed condition, or ``decouple`` names an unknown disturbance.
    """
    fail = decoupling_exists(plant)
    if fail:
        raise MethodNotApplicable(method, fail, alternatives)
    return selected_disturbances(plant, opts.get("decouple"), method)[1]


def plant_with_ed(plant, cols):
    return replace(plant, Ed=plant.Ed[:, cols], Fd=plant.Fd[:, cols], disturbances=())


def pole_error(want, got):
    want, got = np.sort_complex(np.asarray(want, complex)), np.sort_complex(np.asarray(got, complex))
    if want.size != got.size or want.size == 0:
        return 0.0
    # match greedily (repeated poles are sensitive: error ~ eps^(1/multiplicity))
    rest = list(got)
    err = 0.0
    for w in want:
        k = int(np.argmin([abs(w - z) for z in rest]))
        err = max(err, abs(w - rest.pop(k)))
    return float(err / max(np.max(np.abs(want)), 1.0))


DECOUPLE_FIELD = {"decouple": F(List(Str(pattern=r"[A-Za-z_][A-Za-z0-9_.\-]*(\[[0-9]+\])?"),
                                    doc="disturbances to decouple exactly: group names or channels 'group[i]' "
                                        "(all declared by default)"))}


def outputs_and_additive_faults(plant) -> str | None:
    """Applicability of the residual banks built on the additive fault columns: None, or what is missing."""
    if plant.m == 0:
        return "the plant has no outputs"
    if not any(f.additive for f in plant.faults):
        return "no additive faults declared"
    return None


def decoupling_exists(plant) -> str | None:
    """None iff k_d > 0 and the PUIDP is solvable (Ding 2008, Thm 6.2, per the analysis module)."""
    from fdi_cli.analysis.decoupling import puidp

    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kd == 0:
        return "no unknown input to decouple (k_d = 0)"
    if not plant.faults:
        return "no faults declared"
    try:
        pu = puidp(plant)
    except (NumericsError, np.linalg.LinAlgError) as exc:  # pragma: no cover - numerics failure
        return f"the decoupling test failed numerically ({exc})"
    if not pu.get("solvable"):
        return (f"perfect decoupling does not exist: rank[A−pI, E_f, E_d; C, F_f, F_d] = {pu.get('rosenbrock_fd')} is "
                f"not > rank[A−pI, E_d; C, F_d] = {pu.get('rosenbrock_d')} (Thm 6.2)")
    return None


def maximin_post_filter(plant, gen_vector) -> tuple[np.ndarray, dict]:
    """The scalar combination v (1 × p) of the p decoupled residuals of ``gen_vector`` maximising the smallest
    additive fault's gain ‖v R_f,j‖ over probe points, relative to the generator's size there (fault columns of
    unit norm; :func:`fdi_cli.numerics.maximin.maximin_combination`). Ding 2008 leaves the post-filter free
    once d is decoupled (Sec. 6.5); the smallest fault gain chooses it.

    Parameters
    ----------
    plant : Plant
        The plant (its additive faults).
    gen_vector : SS
        The decoupled residual generator [u; y] → r (p outputs).

    Returns
    -------
    tuple
        (v : ndarray, 1 × p; info : dict with ``min_gain``, ``unoptimised_min_gain``, ``dual_bound``,
        ``criterion`` and the ``probe_points`` as [re, im]).
    """
    from fdi_cli.numerics.maximin import maximin_combination
    from fdi_cli.numerics.nullspace import check_points
    from fdi_cli.numerics.statespace import SS

    pts = check_points(plant.A, gen_vector)
    Q = np.moveaxis(gen_vector.freqresp(pts), 1, 0)  # (p, N, k_u + m): one candidate residual per row
    fa = plant.additive_faults
    g = np.zeros((Q.shape[0], len(fa), pts.size), complex)
    for j, f in enumerate(fa):
        e, fc = plant.Ef[:, [f.column]], plant.Ff[:, [f.column]]
        sc = max(float(np.linalg.norm(np.vstack([e, fc]))), 1e-300)
        Gf = SS(plant.A, e / sc, plant.C, fc / sc, gen_vector.ts).freqresp(pts)
        g[:, j, :] = np.einsum("ipk,pk->ip", Q[:, :, plant.ku:], Gf[:, :, 0])
    h, info = maximin_combination(g, Q, "‖v R_f‖ at the probe points")
    info["probe_points"] = [[float(z.real), float(z.imag)] for z in pts]
    return h[None, :], info
