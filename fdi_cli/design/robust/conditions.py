"""Applicability and the cheap necessary conditions of the reference-model designs (Ding 2008, Ch. 8, Secs. 8.3–8.4):
the declared uncertainty kind, robust stability of the declared loop at the nominal plant, at every vertex and inside
the hull, and a common quadratic Lyapunov matrix of the vertex loops (one small LMI). Each is checked before any
design LMI is set up, so an infeasible declaration is refused in seconds with the deciding number."""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import MethodNotApplicable, NumericsError, SpecError
from fdi_cli.numerics.lmi import IPM
from fdi_cli.numerics.stability import is_stable

SOLVER_CHOICES = ["auto", "IPM", "CLARABEL", "SCS"]

def _solvers(opts) -> tuple:
    s = opts.get("solver", "auto")
    return (IPM, "CLARABEL", "SCS") if s in (None, "auto") else (s,)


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
                return (f"the {loop} at vertex {i} of the polytope is unstable ({what} {v:.4g}); the robust LMIs over "
                        f"the polytope (Alg. 8.2, (8.50)) need every vertex {loop} stable: shrink the polytope{'' if closed else ' or close the loop (controller)'}")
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


#: the LMIs of each method that need one Lyapunov matrix for every vertex (the refusal names them)
COMMON_P_LMIS = {"hminus-hinf-polytopic": "the robustness LMIs (8.50) of Sec. 8.4.2 (one P for every vertex)"}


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
           f"fails: {r['deciding']}), so {COMMON_P_LMIS.get(method, 'the common-P LMIs of Lemma 8.2 / Alg. 8.2')} "
           "are infeasible; would help: a "
           "smaller polytope, splitting it into sub-polytopes designed separately, or a controller with more "
           "stability margin")
    if refuse:
        raise NumericsError(f"{method}: {why}")
    return why
