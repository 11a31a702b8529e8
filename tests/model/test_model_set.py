"""Models of a ``multimodel`` set given as transfer matrices (``tf``) or python-control systems
(``fdi_cli.model.model_set``; Ding 2008, Sec. 3.1 realisation, Sec. 8.1 model sets): the columns follow the plant's
signal partition [u | d | process faults], each model is realised minimally in its own coordinates, and a set given
so gives the same models (frequency responses recomputed here from the raw spec arrays, rtol 1e-8), the same
threshold (rtol 1e-6), FAR and verdicts as the same set given in state space in other coordinates; a model with the
wrong output or column count is refused with exit 2 at its YAML path, saying what was expected."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from fdi_cli.api import load_spec
from fdi_cli.errors import SpecError

#: frequencies (rad/s; rad/sample for discrete plants) at which the models' responses are compared
W = np.array([0.03, 0.3, 1.0, 2.5])


def _stable(rng, n, discrete):
    M = rng.standard_normal((n, n))
    if discrete:
        return 0.7 * M / max(abs(np.linalg.eigvals(M)))
    return M - (max(np.linalg.eigvals(M).real) + 1.0) * np.eye(n)


def model_set_spec(seed: int, domain: str = "continuous", controller: bool = False) -> dict:
    """A spec dict (as parsed YAML) with 4 state-space models: 3 states each, models 1 and 3 in random coordinates
    x = T z, model 2 with one more (stable, unobservable) state; faults: a sensor, an actuator and a process fault."""
    rng = np.random.default_rng(seed)
    disc = domain == "discrete"
    A = _stable(rng, 3, disc)
    B, C = rng.standard_normal((3, 1)), rng.standard_normal((2, 3))
    Ed, Fd = rng.standard_normal((3, 2)), 0.3 * rng.standard_normal((2, 2))
    Ep = rng.standard_normal((3, 1))
    models = []
    for i in range(4):
        Ai = A + 0.05 * _stable(rng, 3, disc) * (i > 0)
        Bi, Ci, Edi, Epi = B, C, Ed, Ep
        if i in (1, 3):
            T = rng.standard_normal((3, 3)) + 3 * np.eye(3)
            Ti = np.linalg.inv(T)
            Ai, Bi, Ci, Edi, Epi = Ti @ Ai @ T, Ti @ Bi, Ci @ T, Ti @ Edi, Ti @ Epi
        if i == 2:
            Ai = np.block([[Ai, np.zeros((3, 1))], [np.zeros((1, 3)), (0.5 if disc else -2.0) * np.eye(1)]])
            Bi, Ci = np.vstack([Bi, [[1.0]]]), np.hstack([Ci, np.zeros((2, 1))])
            Edi, Epi = np.vstack([Edi, [[1.0, 0.0]]]), np.vstack([Epi, [[1.0]]])
        nz = Ai.shape[0]
        models.append({"A": Ai.tolist(), "B": Bi.tolist(), "C": Ci.tolist(), "Ed": Edi.tolist(), "Fd": Fd.tolist(),
                       "Ef": np.hstack([np.zeros((nz, 1)), Bi, Epi]).tolist(),
                       "Ff": [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]})
    d = {"fdi": 1, "name": f"mm_tf_{seed}",
         "plant": {"domain": domain, "ts": 0.1, "A": A.tolist(), "B": B.tolist(), "C": C.tolist()},
         "disturbances": [{"name": "d", "B": Ed.tolist(), "D": Fd.tolist(), "bound": {"l2": 1.0}}],
         "noise": {"measurement": {"covariance": (0.01 * np.eye(2)).tolist()}},
         "faults": [{"name": "fs", "kind": "sensor", "output": "y1"}, {"name": "fa", "kind": "actuator", "input": "u1"},
                    {"name": "fp", "kind": "process", "B": Ep.tolist()}],
         "uncertainty": {"multimodel": {"models": models, "weights": [1.0, 1.0, 2.0, 1.0], "nominal": 0}},
         "evaluation": {"function": "rms", "window": 2.0,
                        "threshold": {"method": "simulation", "far": 0.05, "options": {"plants": "sampled"}}},
         "simulation": {"duration": 8.0, "input": {"kind": "sine", "amplitude": [1.0], "frequency": 0.2},
                        "runs": 40, "seed": 3,
                        "scenarios": [{"name": "s_big", "fault": "fs", "start": 4.0, "magnitude": 2.0},
                                      {"name": "a_big", "fault": "fa", "start": 4.0, "magnitude": 2.0},
                                      {"name": "p_tiny", "fault": "fp", "start": 4.0, "magnitude": 1e-4}]}}
    if controller:
        d["controller"] = {"feedback": "positive", "D": [[-0.2, 0.1]]}
    return d


def _tf_of(mo: dict, ts) -> dict:
    """The model as a transfer matrix over [u | d | f_p] (python-control's ss → tf of the raw arrays)."""
    import control

    A, B, C = (np.array(mo[k]) for k in ("A", "B", "C"))
    Ef = np.array(mo["Ef"])
    G = control.tf(control.ss(A, np.hstack([B, np.array(mo["Ed"]), Ef[:, 2:]]), C,
                              np.hstack([np.zeros((2, 1)), np.array(mo["Fd"]), np.zeros((2, 1))]), ts))
    rows = range(G.noutputs)
    return {"num": [[G.num[i][j].tolist() for j in range(G.ninputs)] for i in rows],
            "den": [[G.den[i][j].tolist() for j in range(G.ninputs)] for i in rows]}


def as_tf(d: dict) -> dict:
    out = copy.deepcopy(d)
    ts = 0.1 if d["plant"]["domain"] == "discrete" else 0
    out["uncertainty"]["multimodel"]["models"] = [{"tf": _tf_of(mo, ts)} for mo in d["uncertainty"]["multimodel"]["models"]]
    return out


def _response(mo: dict, discrete: bool) -> np.ndarray:
    """[G_yu G_yd G_yf](jω) (or at e^{jω}) of a model's eight matrices."""
    A = np.asarray(mo["A"])
    B = np.hstack([np.asarray(mo[k]) for k in ("B", "Ed", "Ef")])
    D = np.hstack([np.asarray(mo[k]) for k in ("D", "Fd", "Ff")])
    pts = np.exp(1j * W) if discrete else 1j * W
    return np.array([np.asarray(mo["C"]) @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D for z in pts])


@pytest.mark.parametrize("domain", ["continuous", "discrete"])
def test_tf_models_are_the_state_space_models(domain):
    d = model_set_spec(1, domain)
    ss, tf = (load_spec(x).plant.meta["uncertainty"] for x in (d, as_tf(d)))
    assert [mo["A"].shape[0] for mo in tf.models] == [3, 3, 3, 3]  # minimal: model 2's unobservable state is gone
    for a, b in zip(ss.models, tf.models):
        Ga, Gb = _response(a, domain == "discrete"), _response(b, domain == "discrete")
        assert np.max(np.abs(Ga - Gb)) <= 1e-8 * np.max(np.abs(Ga))
    assert tf.weights == ss.weights and tf.nominal == 0


def test_python_control_systems_in_the_model_list():
    """A ``control.TransferFunction`` and a ``control.StateSpace`` in the list of a spec dict (the Python API), inputs
    [u | d | f_p], are the models the same data gives in YAML form."""
    import control

    d = model_set_spec(2, "discrete")
    ms = d["uncertainty"]["multimodel"]["models"]
    mo = ms[1]
    Ef = np.array(mo["Ef"])
    sys_ss = control.ss(np.array(mo["A"]), np.hstack([np.array(mo["B"]), np.array(mo["Ed"]), Ef[:, 2:]]),
                        np.array(mo["C"]), np.hstack([np.zeros((2, 1)), np.array(mo["Fd"]), np.zeros((2, 1))]), 0.1)
    tfd = _tf_of(ms[3], 0.1)
    api = copy.deepcopy(d)
    api["uncertainty"]["multimodel"]["models"][1] = sys_ss
    api["uncertainty"]["multimodel"]["models"][3] = control.tf(tfd["num"], tfd["den"], 0.1)
    got = load_spec(api).plant.meta["uncertainty"].models
    want = load_spec(d).plant.meta["uncertainty"].models
    for i in (1, 3):
        Ga, Gb = _response(want[i], True), _response(got[i], True)
        assert np.max(np.abs(Ga - Gb)) <= 1e-8 * np.max(np.abs(Ga)), i
    for k in ("A", "B", "C", "Ed", "Ef"):  # a StateSpace keeps its own coordinates
        assert np.allclose(got[1][k], np.asarray(ms[1][k]), rtol=0, atol=1e-14), k
    from fdi_cli.model.uncertainty import from_spec  # the model layer takes the systems directly, too

    plant = load_spec(d).plant
    direct = from_spec({"multimodel": {"models": [ms[0], sys_ss]}}, plant).models[1]
    assert all(np.array_equal(direct[k], got[1][k]) for k in got[1])
    api["uncertainty"]["multimodel"]["models"][3] = control.tf(tfd["num"], tfd["den"])  # continuous in a discrete set
    with pytest.raises(SpecError, match="dt = 0 does not match") as e:
        load_spec(api)
    assert e.value.path == "uncertainty.multimodel.models[3]"


def test_wrong_counts_are_refused_at_the_model(tmp_path):
    import yaml
    from click.testing import CliRunner

    from fdi_cli.cli import main

    d = as_tf(model_set_spec(3))
    bad = copy.deepcopy(d)
    for i in (0, 1):  # a fifth column: the partition has 1 input, 2 disturbance channels, 1 process fault
        bad["uncertainty"]["multimodel"]["models"][3]["tf"]["num"][i].append([1.0])
        bad["uncertainty"]["multimodel"]["models"][3]["tf"]["den"][i].append([1.0, 1.0])
    with pytest.raises(SpecError) as e:
        load_spec(bad)
    assert e.value.exit_code == 2 and e.value.path == "uncertainty.multimodel.models[3].tf.num"
    assert "expected 1 or 3 or 4 columns" in e.value.message and "u1" in e.value.message and "got 5" in e.value.message
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad))
    r = CliRunner().invoke(main, ["validate", str(path)])
    assert r.exit_code == 2 and "uncertainty.multimodel.models[3].tf.num" in r.output and "bad.yaml:" in r.output
    bad = copy.deepcopy(d)
    bad["uncertainty"]["multimodel"]["models"][1]["tf"]["num"].pop()
    bad["uncertainty"]["multimodel"]["models"][1]["tf"]["den"].pop()
    with pytest.raises(SpecError, match="expected 2 rows") as e:
        load_spec(bad)
    assert e.value.path == "uncertainty.multimodel.models[1].tf.num"
    bad = copy.deepcopy(d)  # only the u columns: d and f_p enter the plant's states, so they are required
    tf = bad["uncertainty"]["multimodel"]["models"][2]["tf"]
    tf["num"], tf["den"] = [r[:1] for r in tf["num"]], [r[:1] for r in tf["den"]]
    with pytest.raises(SpecError, match="missing the columns of the disturbance channels") as e:
        load_spec(bad)
    assert e.value.path == "uncertainty.multimodel.models[2]"
    bad = copy.deepcopy(d)
    bad["uncertainty"]["multimodel"]["models"][0]["A"] = [[1.0]]
    with pytest.raises(SpecError, match="give only one of A, tf"):
        load_spec(bad)


@pytest.mark.slow
@pytest.mark.parametrize("domain,controller", [("continuous", True), ("discrete", False)])
def test_tf_set_gives_the_same_threshold_far_and_verdicts(domain, controller):
    """The nominal unified design with a simulation threshold over the models: the set in tf form gives the threshold
    of the set in state space (rtol 1e-6: the same Monte Carlo signals on the same input-output models, rounding
    apart), the same FAR and FDR over the models and the same verdicts; the d → r gains over the models agree."""
    from fdi_cli.analysis.robust_generators import sampled_gains
    from fdi_cli.assessment import assess
    from fdi_cli.pipeline import design_one

    out = []
    for d in (model_set_spec(4, domain, controller), as_tf(model_set_spec(4, domain, controller))):
        s = load_spec(d)
        o = design_one(s, s.designs[0], "unified", {})
        th, a, _ = assess(s, o)
        gains = sampled_gains(s.plant, s.plant.meta["uncertainty"], o.result.generator.system, count=4, seed=0)
        out.append((th["value"], a["uncertainty"], gains))
    (t1, u1, g1), (t2, u2, g2) = out
    assert t2 == pytest.approx(t1, rel=1e-6)
    assert u2["far"] == u1["far"] and u2["plants"] == u1["plants"] == 4
    for name, sc in u1["scenarios"].items():
        assert u2["scenarios"][name]["fdr"] == sc["fdr"], name
        assert u2["verdict"][name]["verdict"] == u1["verdict"][name]["verdict"], name
    assert g2["max"] == pytest.approx(g1["max"], rel=1e-6)
