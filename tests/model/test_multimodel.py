"""``multimodel`` uncertainty: a finite set of LTI models, each in its own state coordinates (Ding 2008, Sec. 8.1;
thresholds over a model set, Sec. 9.2, 11.3). The models are enumerated, never sampled; the Ch. 8 LMI designs
(common state coordinates) refuse the set by name."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import random_plant

from fdi_cli.design.registry import get_method
from fdi_cli.errors import SpecError
from fdi_cli.model.uncertainty import Multimodel, from_spec


def model_set(seed: int = 0):
    """Nominal discrete plant and 5 perturbed models: two in random similarity coordinates, one with an added
    stable, unobservable mode (n + 1 states)."""
    rng = np.random.default_rng(seed)
    p = random_plant(rng, n=3, m=2, ku=1, kd=1, kf=2, domain="discrete")
    models = []
    for i in range(5):
        mo = {k: getattr(p, k) + (0.005 * rng.standard_normal(getattr(p, k).shape) if k in ("A", "B", "C") else 0)
              for k in ("A", "B", "C", "D", "Ed", "Fd", "Ef", "Ff")}
        if i in (1, 2):  # x = T z
            T = rng.standard_normal((3, 3)) + 3 * np.eye(3)
            Ti = np.linalg.inv(T)
            mo = {**mo, "A": Ti @ mo["A"] @ T, "B": Ti @ mo["B"], "C": mo["C"] @ T, "Ed": Ti @ mo["Ed"],
                  "Ef": Ti @ mo["Ef"]}
        if i == 3:  # an extra stable mode, driven by u, not seen at the outputs
            mo = {**mo, "A": np.block([[mo["A"], np.zeros((3, 1))], [np.zeros((1, 3)), 0.5 * np.eye(1)]]),
                  "B": np.vstack([mo["B"], [[1.0]]]), "C": np.hstack([mo["C"], np.zeros((2, 1))]),
                  "Ed": np.vstack([mo["Ed"], [[0.0]]]), "Ef": np.vstack([mo["Ef"], np.zeros((1, 2))])}
        models.append(mo)
    U = from_spec({"multimodel": {"models": models, "weights": [1, 1, 1, 1, 2]}}, p)
    return replace(p, meta={"uncertainty": U}), U


def test_models_enumerated_and_gains_bounded():
    from fdi_cli.analysis.robust_generators import sampled_gains
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import hinf_norm

    plant, U = model_set()
    assert isinstance(U, Multimodel) and U.count == 5 and U.weights[-1] == pytest.approx(2 / 6)
    plants = U.sample(plant, 2, np.random.default_rng(0))
    assert [pv.n for pv in plants] == [3, 3, 3, 4, 3]
    gen = get_method("fdf").design(plant, {}).generator.system
    per_model = [hinf_norm(internal_form(pv, gen).block("d")) for pv in plants]
    sg = sampled_gains(plant, U, gen, count=5, seed=0)
    assert np.all(np.isfinite(per_model))
    assert max(per_model) <= sg["max"] * (1 + 1e-9)


def test_ch8_lmi_designs_refuse_by_name():
    plant, _ = model_set()
    for name in ("refmodel-polytopic", "refmodel-normbounded", "stochastic-refmodel"):
        reason = get_method(name).applies(plant)
        assert reason and "multimodel uncertainty: the models have no common state coordinates" in reason


def test_shapes_located():
    plant, U = model_set()
    bad = [dict(mo) for mo in U.models]
    bad[3] = {k: v for k, v in bad[3].items() if k != "Ef"}
    with pytest.raises(SpecError) as e:
        from_spec({"multimodel": {"models": bad}}, plant)
    assert "models[3].Ef" in e.value.path
    bad = [dict(mo) for mo in U.models]
    bad[1]["C"] = np.zeros((2, 4))
    with pytest.raises(SpecError) as e:
        from_spec({"multimodel": {"models": bad}}, plant)
    assert "models[1].C" in e.value.path


def test_omitted_matrices_are_the_plants_never_silently_zero():
    """A model given by A and C only (the plant's state dimension) has the plant's B, D, E_d, F_d, E_f, F_f; a model
    of another state dimension without its B is refused at models[i].B. Before: B, D, E_d, F_d defaulted to zero,
    so the input and the disturbance did not act on such a model (a FAR over the set too optimistic)."""
    plant, U = model_set()
    ms = [dict(mo) for mo in U.models]
    ms[0] = {"A": ms[0]["A"], "C": ms[0]["C"]}
    got = from_spec({"multimodel": {"models": ms}}, plant).models[0]
    for k in ("B", "D", "Ed", "Fd", "Ef", "Ff"):
        assert np.array_equal(got[k], getattr(plant, k)), k
    ms[3] = {k: v for k, v in ms[3].items() if k != "B"}  # the model with 4 states
    with pytest.raises(SpecError) as e:
        from_spec({"multimodel": {"models": ms}}, plant)
    assert e.value.path.endswith("models[3].B") and "input matrix B" in e.value.message


def test_a_single_model_is_refused_with_its_count():
    """A model set of one model: exit 2 at uncertainty.multimodel.models, saying 1 was given (before: 'got an empty
    list')."""
    import yaml

    from fdi_cli.api import load_spec
    from fdi_cli.spec import resolve_spec_path

    data = yaml.safe_load(resolve_spec_path("vehicle_lateral").read_text())
    one = {"A": data["plant"]["A"], "C": data["plant"]["C"]}
    data["uncertainty"] = {"multimodel": {"models": [one]}}
    with pytest.raises(SpecError, match="at least 2 entries, got 1$") as e:
        load_spec(data)
    assert e.value.path == "uncertainty.multimodel.models" and e.value.exit_code == 2
