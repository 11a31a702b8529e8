"""Ch. 8 designs on a closed-loop set of models (Ding 2008, Sec. 3.6 with Sec. 8.1): a seeded open-loop unstable
plant, a stabilising static output feedback and perturbed models, some in their own state coordinates, declared as
``multimodel`` uncertainty. Every Ch. 8 method refuses the set by name in seconds; the route the refusal names (a
nominal design with a threshold over the models) and the common-coordinate polytope of the same models are checked
on every model's closed loop, composed independently."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
from conftest import random_closed_loop_plant

from fdi_cli.design.registry import all_methods, get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.uncertainty import MULTIMODEL_REFUSAL, Multimodel, Polytopic

_KEYS = ("A", "B", "C", "D", "Ed", "Fd", "Ef", "Ff")


def closed_loop_model_set(seed: int, n: int = 6, count: int = 7):
    """(plant with the multimodel declared, the same models as a polytope in the plant's coordinates, the static
    gain K). The models are the polytope's vertex plants; every second one is given in random coordinates x = T z
    (a similarity per model, condition number ≤ ~10)."""
    p, U, K = random_closed_loop_plant(seed, n=n, nv=count)
    rng = np.random.default_rng(100 + seed)
    common = [{k: np.array(getattr(pv, k)) for k in _KEYS} for pv in U.vertex_plants(p)]
    models = []
    for i, mo in enumerate(common):
        if i % 2:
            T = rng.standard_normal((n, n)) + 3 * np.eye(n)
            Ti = np.linalg.inv(T)
            mo = {**mo, "A": Ti @ mo["A"] @ T, "B": Ti @ mo["B"], "C": mo["C"] @ T, "Ed": Ti @ mo["Ed"],
                  "Ef": Ti @ mo["Ef"]}
        models.append(mo)
    MM = Multimodel(tuple(models), nominal=None)
    poly = Polytopic(tuple({k: v[k] for k in ("A", "B", "C", "D", "Ed", "Fd")} for v in common))
    return replace(p, meta={**p.meta, "uncertainty": MM}), poly, K


def _ch8():
    return [m.name for m in all_methods() if m.chapter == 8]


def _loop_gains(plant, gen):
    """Stability and ‖d → r‖∞ of ``gen`` composed with every model's closed loop (model.loop.compose_generator),
    in the model's own coordinates."""
    from fdi_cli.model.loop import compose_generator
    from fdi_cli.numerics.norms import hinf_norm
    from fdi_cli.numerics.stability import is_stable

    K = plant.meta["controller"]
    out = []
    for pv in plant.meta["uncertainty"].model_plants(plant):
        full, sl = compose_generator(pv, K, gen)
        ok = is_stable(np.linalg.eigvals(full.A), plant.discrete)
        out.append((ok, hinf_norm(full.columns(list(range(sl["d"].start, sl["d"].stop)))) if ok else np.inf))
    return out


def test_model_set_is_an_unstable_plant_in_a_stable_loop():
    from fdi_cli.design.robust.conditions import loop_matrix
    from fdi_cli.numerics.stability import is_stable

    plant, _, _ = closed_loop_model_set(0)
    models = plant.meta["uncertainty"].model_plants(plant)
    assert len(models) == 7 and not is_stable(np.linalg.eigvals(plant.A), False)
    assert all(is_stable(np.linalg.eigvals(loop_matrix(pv)), False) for pv in models)
    assert not np.allclose(models[1].A, models[0].A, atol=0.5)  # its own coordinates


@pytest.mark.parametrize("seed,n,count", [(0, 6, 7), (2, 12, 11)])
def test_every_ch8_method_refuses_the_closed_loop_model_set_by_name_in_seconds(seed, n, count):
    plant, _, _ = closed_loop_model_set(seed, n=n, count=count)
    names = _ch8()
    assert len(names) >= 6
    for name in names:
        m = get_method(name)
        t = time.process_time()
        why = m.applies(plant)
        assert why is not None and "multimodel uncertainty" in why, name
        with pytest.raises(MethodNotApplicable, match="multimodel uncertainty"):
            m.design(plant, {})
        assert time.process_time() - t < 10, name
    assert "nominal design" in MULTIMODEL_REFUSAL


def test_the_named_route_nominal_design_over_every_model_closed_loop():
    """The refusal's route: the nominal unified design; stable on every model's closed loop, and the gain over the
    set the threshold uses (sampled_gains enumerates the models) is the independently composed maximum."""
    from fdi_cli.analysis.robust_generators import sampled_gains

    plant, _, _ = closed_loop_model_set(0)
    gen = get_method("unified").design(plant, {}).generator.system
    own = _loop_gains(plant, gen)
    assert all(ok for ok, _ in own)
    s = sampled_gains(plant, plant.meta["uncertainty"], gen, count=1)
    assert len(s["gains"]) == 7 and s["stable"].all()
    assert s["max"] == pytest.approx(max(g for _, g in own), rel=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["refmodel-polytopic", "hminus-hinf-polytopic"])
def test_polytope_of_the_models_certifies_every_model_in_its_own_coordinates(name):
    """The same 7 models in common coordinates, declared as a polytope, default options at the full budget
    (hminus-hinf-polytopic: γ found by its default search): the design's certified d → r gain γ bounds the gain of the
    exported generator composed with every model in its own coordinates, γ (1 + 1e-6), all closed loops stable with
    the generator. (The gain is invariant under the model's similarity, the certificate is not computed from those
    realisations.) The CPU time is printed, and asserted (≤ 10 s, the criterion) for hminus-hinf-polytopic at the full
    budget only: a timed assert must not fail on a loaded machine, and refmodel-polytopic is too close to it. Measured
    idle: refmodel-polytopic 8.1 s CPU with its default solve budget (γ_ref 0.010548; 12.6 s before the IPM's plateau
    stop, the reuse of solved analyses and the balanced fixed-P syntheses), hminus-hinf-polytopic 1.06 s with its γ
    search (12.5 s when called with numpy's BLAS at two threads, before sdp.blas_limited)."""
    from budget import SLOW

    from fdi_cli.analysis.robust_generators import sampled_gains

    # at the full budget the default options (the criterion: ≤ 10 s CPU); below it refmodel-polytopic runs its
    # common-P rounds only (lyapunov: common, about 5 s; the vertex-dependent rounds are checked by test_design_ch8
    # and test_robust_closed_loop), the certificate re-derived for the (L, V) returned whichever rounds ran, with the
    # wall-clock cap out of reach so that the same rounds run under any load
    plant, poly, _ = closed_loop_model_set(0)
    if name == "hminus-hinf-polytopic":
        opts = {} if SLOW >= 1 else {"time_limit": 3600}
    else:
        opts = {} if SLOW >= 1 else {"lyapunov": "common", "time_limit": 3600}
    t = time.process_time()
    res = get_method(name).design(replace(plant, meta={**plant.meta, "uncertainty": poly}), opts)
    cpu = time.process_time() - t
    print(f"{name}: {cpu:.2f} s CPU on 7 models, n = 6")
    g = res.checks.get("certified_gamma_dr") or res.checks.get("gamma")
    own = _loop_gains(plant, res.generator.system)
    assert all(ok for ok, _ in own)
    assert max(gain for _, gain in own) <= g * (1 + 1e-6)
    s = sampled_gains(plant, poly, res.generator.system, count=poly.count)
    assert s["max"] == pytest.approx(max(gain for _, gain in own), rel=1e-5)
    if SLOW >= 1 and name == "hminus-hinf-polytopic":
        assert cpu < 10, f"{name}: {cpu:.1f} s CPU"


@pytest.mark.slow
def test_hminus_default_gamma_is_the_smallest_verified_one_within_its_bracket():
    """hminus-hinf-polytopic without gamma on the 7 models as a polytope (n = 6 closed loop): the γ search ends
    converged within its work budget (the wall-clock cap out of reach, so that the same probes run under any load),
    the (w, d) → r gain of the exported generator composed independently with every vertex loop, 200 sampled loops
    and every model in its own coordinates is ≤ γ (1 + 1e-6), all stable, the swept vertex H− index of f → r is
    ≥ γ1 (1 − 1e-6); and the design at γ (1 − gamma_search_rtol), γ given, is refused by name (so γ is within the
    bracket tolerance of the smallest γ with a verified solution)."""
    from fdi_cli.design.robust.gamma_search import SEARCH_BUDGET
    from fdi_cli.errors import NumericsError
    from fdi_cli.model.loop import compose_generator
    from fdi_cli.numerics.defaults import defaults
    from fdi_cli.numerics.norms import hinf_norm, hminus_details
    from fdi_cli.numerics.stability import is_stable

    plant, poly, _ = closed_loop_model_set(0)
    K = plant.meta["controller"]
    pp = replace(plant, meta={**plant.meta, "uncertainty": poly})
    res = get_method("hminus-hinf-polytopic").design(pp, {"time_limit": 3600})
    c, rtol = res.checks, defaults["gamma_search_rtol"]
    lo, hi = c["gamma_search_bracket"]
    assert c["gamma_source"] == "search" and c["gamma_search_converged"] and not res.warnings
    assert 0 < lo < hi == c["gamma"] <= lo * (1 + rtol) * (1 + 1e-12)
    assert c["gamma_search_solves"] <= SEARCH_BUDGET and len(c["gamma_search_probes"]) == c["gamma_search_solves"] - 1
    gamma, gen = c["gamma"], res.generator.system
    rng = np.random.default_rng(3)
    loops = list(poly.vertex_plants(pp)) + list(poly.sample(pp, 200, rng, include_vertices=False))
    for i, pv in enumerate(loops):
        full, sl = compose_generator(pv, K, gen)
        assert is_stable(np.linalg.eigvals(full.A), False), i
        assert hinf_norm(full.columns(list(range(sl["ref"].start, sl["d"].stop)))) <= gamma * (1 + 1e-6), i
        if i < poly.count:
            fr = full.columns(list(range(sl["f"].start, sl["f"].stop)))
            assert hminus_details(fr)["value"] >= c["gamma1_hminus_vertex"] * (1 - 1e-6), i
    own = _loop_gains(plant, gen)
    assert all(ok for ok, _ in own) and max(g for _, g in own) <= gamma * (1 + 1e-6)
    with pytest.raises(NumericsError, match="Sec. 8.4.2 H−/H∞ design"):
        get_method("hminus-hinf-polytopic").design(pp, {"gamma": gamma * (1 - rtol)})
