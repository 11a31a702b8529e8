"""Spec loader behaviour (DESIGN §4): numeric strings, error paths and lines, flat lists, unknown keys,
fault columns (Ding 2008, eqs. 3.33–3.35: sensor F_f = e_i, actuator E_f = B col and F_f = D col),
multiplicative faults (eq. 3.36), tf plants, controller normalisation (Sec. 3.6, eq. 3.45)."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.errors import SpecError
from fdi_cli.spec import benchmark_names, load_spec


def base(**over):
    spec = {
        "fdi": 1, "name": "t",
        "plant": {"domain": "continuous", "ts": 0.1, "inputs": ["u1", "u2"], "outputs": ["y1", "y2"],
                  "A": [[-1.0, 0.5], [0.0, -2.0]], "B": [[1.0, 0.0], [0.5, 2.0]],
                  "C": [[1.0, 0.0], [0.0, 1.0]], "D": [[0.1, 0.0], [0.0, 0.3]]},
        "faults": [{"name": "fa", "kind": "actuator", "input": "u2"},
                   {"name": "fs", "kind": "sensor", "output": "y2"}],
        "design": {"method": "fdf"},
    }
    spec.update(over)
    return spec


TEXT = """\
fdi: 1
name: t
plant:
  domain: continuous
  ts: 1e-3
  A: [[-1e0, 2.5e-1], ["0", -2]]
  B: [1, 0.5]
  C: [[1, 0]]
faults:
  - {name: f1, kind: actuator, input: u1}
"""


def test_numeric_strings_are_numbers(write_spec):
    s = load_spec(write_spec(TEXT))
    # PyYAML reads 1e-3, 1e0, 2.5e-1 as strings (no dot before the exponent); the loader converts
    assert s.plant.ts == pytest.approx(1e-3)
    np.testing.assert_array_equal(s.plant.A, [[-1.0, 0.25], [0.0, -2.0]])


def test_flat_list_is_one_column(write_spec):
    s = load_spec(write_spec(TEXT))
    assert s.plant.B.shape == (2, 1)
    np.testing.assert_array_equal(s.plant.B[:, 0], [1.0, 0.5])


def test_non_numeric_string_rejected_with_path_and_line(write_spec):
    bad = TEXT.replace('["0", -2]', '["zero", -2]')
    with pytest.raises(SpecError) as ei:
        load_spec(write_spec(bad))
    e = ei.value
    assert e.path == "plant.A[1][0]"
    assert e.line == 6  # the line of `A:` row in TEXT (1-based)
    assert "number" in e.message and "zero" in e.message
    assert f":{e.line}:" in str(e) and "plant.A[1][0]" in str(e)


def test_unknown_key_rejected_with_hint(write_spec):
    bad = TEXT.replace("  ts: 1e-3", "  ts: 1e-3\n  outptus: [y1]")
    with pytest.raises(SpecError) as ei:
        load_spec(write_spec(bad))
    assert ei.value.path == "plant.outptus"
    assert "did you mean 'outputs'" in ei.value.message
    assert ei.value.line == 6


def test_unknown_top_level_key_hint(write_spec):
    with pytest.raises(SpecError) as ei:
        load_spec(write_spec(base(requirments={"far": 0.1})))
    assert "did you mean 'requirements'" in str(ei.value)


def test_actuator_and_sensor_fault_columns(write_spec):
    s = load_spec(write_spec(base()))
    p = s.plant
    fa, fs = p.fault("fa"), p.fault("fs")
    Ea, Fa = p.fault_columns(fa)
    np.testing.assert_array_equal(Ea[:, 0], p.B[:, 1])  # E_f = B column of u2
    np.testing.assert_array_equal(Fa[:, 0], p.D[:, 1])  # F_f = D column of u2
    Es, Fs = p.fault_columns(fs)
    np.testing.assert_array_equal(Es[:, 0], [0, 0])
    np.testing.assert_array_equal(Fs[:, 0], [0, 1])  # F_f = e_2
    assert fa.target == "u2" and fs.target == "y2"


def test_process_fault_columns(write_spec):
    spec = base(faults=[{"name": "fp", "kind": "process", "B": [0.3, -0.7], "D": [0.0, 2.0]},
                        {"name": "fq", "kind": "process", "B": [1.0, 1.0]}])
    p = load_spec(write_spec(spec)).plant
    E, F = p.fault_columns(p.fault("fp"))
    np.testing.assert_array_equal(E[:, 0], [0.3, -0.7])
    np.testing.assert_array_equal(F[:, 0], [0.0, 2.0])
    E, F = p.fault_columns(p.fault("fq"))
    np.testing.assert_array_equal(F[:, 0], [0.0, 0.0])  # D omitted = zeros


def test_multiplicative_fault_matrices(write_spec):
    spec = base(faults=[{"name": "th", "kind": "multiplicative", "A": [[0.0, 0.1], [0.0, -0.2]],
                         "C": [[0.5, 0.0], [0.0, 0.0]], "range": [0.0, 2.0]}])
    p = load_spec(write_spec(spec)).plant
    f = p.fault("th")
    assert not f.additive and f.range == (0.0, 2.0)
    np.testing.assert_array_equal(f.dA, [[0.0, 0.1], [0.0, -0.2]])
    np.testing.assert_array_equal(f.dC, [[0.5, 0.0], [0.0, 0.0]])
    assert f.dB is None and f.dD is None
    pf = p.with_faults({"th": 2.0})  # A + θ dA (eq. 3.36)
    np.testing.assert_allclose(pf.A, p.A + 2.0 * f.dA)
    np.testing.assert_allclose(pf.C, p.C + 2.0 * f.dC)


def test_multiplicative_wrong_shape_rejected(write_spec):
    spec = base(faults=[{"name": "th", "kind": "multiplicative", "B": [[1.0, 0.0, 0.0]]}])
    with pytest.raises(SpecError) as ei:
        load_spec(write_spec(spec))
    assert ei.value.path == "faults[0].B"


@pytest.mark.parametrize("domain", ["continuous", "discrete"])
def test_tf_plant_realised(write_spec, domain):
    # G(p) = [ (p + 2)/(p^2 + 3p + 2)   1/(p + 3) ; 0.5/(p + 1)   (2p)/(p^2 + 3p + 2) ]  (continuous)
    num = [[[1, 2], [1]], [[0.5], [2, 0]]]
    den = [[[1, 3, 2], [1, 3]], [[1, 1], [1, 3, 2]]]
    if domain == "discrete":
        den = [[[1, -0.5, 0.06], [1, -0.2]], [[1, 0.4], [1, -0.5, 0.06]]]
    spec = {"fdi": 1, "name": "tf", "plant": {"domain": domain, "ts": 0.1, "inputs": ["a", "b"],
                                               "tf": {"num": num, "den": den}},
            "faults": [{"name": "fa", "kind": "actuator", "input": "b"}]}
    p = load_spec(write_spec(spec)).plant
    assert p.B.shape[1] == 2 and p.C.shape[0] == 2
    rng = np.random.default_rng(3)
    pts = rng.uniform(0.2, 3.0, 5) * np.exp(1j * rng.uniform(0.1, 3.0, 5))
    for z in pts:
        G = p.C @ np.linalg.solve(z * np.eye(p.n) - p.A, p.B) + p.D
        want = np.array([[np.polyval(num[i][j], z) / np.polyval(den[i][j], z) for j in range(2)] for i in range(2)])
        np.testing.assert_allclose(G, want, rtol=1e-8, atol=1e-10)
    # the actuator fault column is the realised B column
    E, F = p.fault_columns(p.fault("fa"))
    np.testing.assert_array_equal(E[:, 0], p.B[:, 1])
    np.testing.assert_array_equal(F[:, 0], p.D[:, 1])


def test_controller_negative_feedback_normalised(write_spec):
    # negative: u = K (w − y_m), K = (Ac, Bc, Cc, Dc) ⇒ positive form x_c' = Ac x_c − Bc y + Bc w,
    # u = Cc x_c − Dc y + Dc w (DESIGN §4 controller doc, Ding 2008 eq. 3.45)
    spec = base(controller={"A": [[-5.0]], "B": [[1.0, 2.0]], "C": [[3.0], [4.0]],
                            "D": [[0.5, 0.0], [0.0, 0.25]], "feedback": "negative"})
    c = load_spec(write_spec(spec)).controller
    np.testing.assert_array_equal(c.A, [[-5.0]])
    np.testing.assert_array_equal(c.B, [[-1.0, -2.0]])
    np.testing.assert_array_equal(c.C, [[3.0], [4.0]])
    np.testing.assert_array_equal(c.D, [[-0.5, 0.0], [0.0, -0.25]])
    np.testing.assert_array_equal(c.Bw, [[1.0, 2.0]])
    np.testing.assert_array_equal(c.Dw, [[0.5, 0.0], [0.0, 0.25]])
    assert c.measured == (0, 1)


def test_controller_positive_feedback_kept(write_spec):
    spec = base(controller={"D": [[0.5, 0.0], [0.0, 0.25]], "feedback": "positive"})
    c = load_spec(write_spec(spec)).controller
    np.testing.assert_array_equal(c.D, [[0.5, 0.0], [0.0, 0.25]])
    np.testing.assert_array_equal(c.Dw, np.eye(2))  # Dw defaults to identity


def test_bare_benchmark_name_resolves(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # works from any directory
    s = load_spec("three_tank")
    assert s.name == "three_tank" and s.plant.n == 3
    assert set(benchmark_names()) >= {"dc_motor", "inverted_pendulum", "three_tank", "vehicle_lateral", "ehsa"}
    with pytest.raises(SpecError):
        load_spec("no_such_benchmark")


def test_json_schema_has_every_top_level_key():
    import json

    from fdi_cli.spec.format import SPEC, json_schema

    sch = json_schema()
    assert isinstance(sch, dict)
    json.dumps(sch)  # serialisable
    assert sch["type"] == "object" and sch["additionalProperties"] is False
    for key in ("fdi", "name", "plant", "disturbances", "noise", "faults", "uncertainty", "controller",
                "design", "designs", "evaluation", "requirements", "simulation", "report"):
        assert key in sch["properties"], key
    assert set(sch["properties"]) == set(SPEC.fields)
    assert {"fdi", "name", "plant", "faults"} <= set(sch["required"])


def test_json_schema_accepts_benchmarks_if_validator_available():
    jsonschema = pytest.importorskip("jsonschema")
    import yaml

    from fdi_cli.spec import resolve_spec_path
    from fdi_cli.spec.format import json_schema

    validator = jsonschema.Draft202012Validator(json_schema())
    for b in benchmark_names():
        data = yaml.safe_load(resolve_spec_path(b).read_text())
        errors = list(validator.iter_errors(data))
        assert not errors, (b, errors[0].message)


def test_an_evaluation_window_longer_than_the_run_is_refused(write_spec):
    from fdi_cli.errors import SpecError
    from fdi_cli.spec import load_spec

    text = ("fdi: 1\nname: w\nplant: {domain: continuous, ts: 0.1, A: [[-1.0]], B: [[1.0]], C: [[1.0]]}\n"
            "faults: [{name: s, kind: sensor, output: y1}]\n"
            "evaluation: {function: rms, window: 50.0, threshold: {method: norm}}\n"
            "simulation: {duration: 20.0, runs: 10}\n")
    with pytest.raises(SpecError, match="50 s is longer than the simulated run") as exc:
        load_spec(write_spec(text))
    assert exc.value.path == "evaluation.window" and exc.value.line == 5


def test_a_spec_name_the_file_system_refuses_is_a_spec_error():
    """A name too long for the file system (Errno 36) is bad input (exit 2), not an internal OSError."""
    with pytest.raises(SpecError, match="cannot read the file") as exc:
        load_spec("a" * 300)
    assert exc.value.exit_code == 2
