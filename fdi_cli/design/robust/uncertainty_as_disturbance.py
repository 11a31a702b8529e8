"""``uncertainty-as-disturbance`` — Ding 2008, Sec. 8.2, (8.17)–(8.18): φ = Δ[G H J][x; u; d] treated as an extra
unknown input, E_d̃ = [E, E_d], F_d̃ = [F, F_d], and any Ch. 7 method (default ``unified``) applied to the extended
plant."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.design.robust.conditions import _kind_defect, _solvers, plant_uncertainty
from fdi_cli.design.robust.refmodel import COMMON_OPTIONS
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.spec.schema import AnyValue, Dict, F, Map, Num, Str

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
    from fdi_cli.analysis.robust_generators import generator_hinf_bound

    if plant.kd:
        try:
            cert = generator_hinf_bound(plant, unc, gen.system, "d", solvers=_solvers(opts))
            checks["certified_gamma_dr"] = cert["gamma"]
            checks["certified_gamma_dr_lemma"] = cert["lemma"]
            checks["certified_gamma_dr_margins"] = cert["margins"]
        except NumericsError as exc:
            checks["certified_gamma_dr"] = None
            checks["certified_gamma_dr_missing"] = str(exc)
            warnings.append(f"no robust d → r certificate: {exc}")
    if L is not None:
        checks["L_norm"] = float(np.linalg.norm(L, 2))
    from fdi_cli.design.robust.certificates import postfilter_collapse

    V = gen.matrices.get("V")
    V = np.eye(len(gen.residuals)) if V is None else np.asarray(V)
    coll, why = postfilter_collapse(plant, gen.system, V, V)  # no reference model: the residual's collapse
    checks.update(coll)
    if why:
        warnings.append(why)
    rg = ResidualGenerator(gen.system, "uncertainty-as-disturbance", opts, gen.residuals,
                           dict(gen.matrices), gen.groups, gen.signatures, gen.estimates)
    notes = [f"Sec. 8.2: φ = Δ[G H J][x; u; d] modelled as an unknown input (weight {w:g}), base method {base_name}; "
             "conservative (the structure of Δ is ignored, Remark 8.1)"] + list(res.notes)
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


METHODS = [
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
