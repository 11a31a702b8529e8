"""Nonlinear plants in simulation: whitelisted expressions, linearisation, the vectorised RK4 simulator.

References: Ding (2008), Sec. 3.7.2 (LIP100 nonlinear model 3.55–3.56, linear model 3.57) and Sec. 3.7.3
(DTS200 Torricelli model, linear model 3.66), with the corrections stated at each test (the printed A[3][4]
sign, the printed point not an equilibrium).
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import yaml
from conftest import plant_spec_dict, random_plant

from fdi_cli.model.expressions import ExpressionError, ExpressionSystem, compile_expression
from fdi_cli.model.linearise import NonlinearPlant, compare_linearisation, linearise
from fdi_cli.spec import load_spec
from fdi_cli.spec.__init__ import BENCHMARK_DIR

# ---- expressions -----------------------------------------------------------------------------------


def test_compiled_expression_matches_numpy():
    x = np.linspace(0.1, 3.0, 7)
    c = compile_expression("a*sqrt(x) - sign(x - 1)*abs(x - 1)**1.5 + arctan2(x, 2) + minimum(x, b)/exp(-x)",
                           {"x"}, {"a": 2.0, "b": 1.5})
    ref = 2 * np.sqrt(x) - np.sign(x - 1) * np.abs(x - 1) ** 1.5 + np.arctan2(x, 2) + np.minimum(x, 1.5) / np.exp(-x)
    assert np.allclose(c.value({"x": x}), ref, rtol=1e-14)
    assert c.names == {"x"}
    # parameters only: folded to a constant at compile time
    assert compile_expression("2*a + sin(0)", set(), {"a": 1.5}).constant == 3.0


def test_expression_system_definitions_and_usage():
    es = ExpressionSystem({"k": "2*a", "q": "k*x + th"}, {"o": "q + 1", "p": "y"}, {"x", "y", "th", "z"}, {"a": 3})
    out = es.evaluate({"x": np.array([1.0, 2.0]), "y": 5.0, "th": 0.0, "z": 1.0})
    assert np.allclose(out["o"], [7.0, 13.0]) and out["p"] == 5.0
    assert es.uses("th") and es.uses("x") and not es.uses("z")  # th used through the definition q


BAD = {
    "attribute": "h1.real",
    "import": "__import__('os').system('true')",
    "unlisted_call": "eval('1')",
    "dunder": "__builtins__",
    "lambda": "(lambda: 1)()",
    "subscript": "h1[0]",
    "comprehension": "sum([h for h in h1])",
    "string": "'abc'",
    "keyword": "sqrt(x=h1)",
    "statement": "import os",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_whitelist_rejects(name):
    with pytest.raises(ExpressionError):
        compile_expression(BAD[name], {"h1", "h"})


def _three_tank_yaml() -> dict:
    return yaml.safe_load((BENCHMARK_DIR / "three_tank.yaml").read_text())


@pytest.mark.parametrize("name", ["attribute", "import", "unlisted_call", "dunder", "lambda", "subscript",
                                  "comprehension"])
def test_validate_rejects_outside_whitelist(name, tmp_path):
    """`fdi validate` exits 2 and names the YAML path of the offending expression. One case ("import") runs the real
    command in a subprocess (the process exit code); the others run it in-process (click's CliRunner: same command,
    same exit code, without the interpreter start-up)."""
    from click.testing import CliRunner

    from fdi_cli.cli import main

    spec = _three_tank_yaml()
    spec["plant"]["nonlinear"]["dynamics"]["h1"] = BAD[name]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    if name == "import":
        proc = subprocess.run([sys.executable, "-m", "fdi_cli", "validate", str(path)], capture_output=True, text=True,
                              timeout=60)
        code, output = proc.returncode, proc.stdout + proc.stderr
    else:
        res = CliRunner().invoke(main, ["validate", str(path)])
        code, output = res.exit_code, res.output
    assert code == 2, output
    assert "plant.nonlinear.dynamics.h1" in output


# ---- linearisation of the benchmarks ---------------------------------------------------------------

def _model(name):
    s = load_spec(name)
    return s, NonlinearPlant(s.nonlinear, s.plant)


def test_three_tank_linearisation():
    s, m = _model("three_tank")
    # at the printed point h = (45, 15, 30): the unrounded A from the Torricelli model and (3.66) to its 4 decimals
    lin = linearise(m, [45.0, 15.0, 30.0], [39.4569, 12.8664])
    A_exact = np.array([[-0.00854045, 0, 0.00854045], [0, -0.01949452, 0.00835479],
                        [0.00854045, 0.00835479, -0.01689525]])
    assert np.max(np.abs(lin["A"] - A_exact)) < 1e-8
    assert np.max(np.abs(lin["A"] - s.plant.A)) < 5.1e-5
    assert np.max(np.abs(lin["B"] - s.plant.B)) < 1e-5 and np.max(np.abs(lin["B"][:2] - np.eye(2) / 154)) < 1e-10
    assert np.allclose(lin["C"], np.eye(3), atol=1e-9) and np.allclose(lin["D"], 0, atol=1e-9)
    # the printed point is not an equilibrium: dh3/dt = +0.00557 cm/s (recomputed from the model of Sec. 3.7.3)
    xd, _ = m.evaluate(np.array([[45.0, 15.0, 30.0]]), np.array([[39.4569, 12.8664]]), 0.0)
    assert abs(xd[0, 2] - 0.0055699) < 2e-6 and np.all(np.abs(xd[0, :2]) < 1e-5)
    # at the spec's operating point (the exact equilibrium): the draft's A_linearised, relative mismatch ~1 %
    cmp = compare_linearisation(m)
    assert cmp["equilibrium_residual_norm"] < 1e-9
    A_eq = np.array([[-0.00863587, 0, 0.00863587], [0, -0.0194042, 0.00826448], [0.00863587, 0.00826448, -0.01690035]])
    assert np.max(np.abs(cmp["linearised"]["A"] - A_eq)) < 1e-8
    assert 0.005 < cmp["matrices"]["A"]["relative"] < 0.015
    assert cmp["matrices"]["B"]["relative"] < 2e-3 and cmp["matrices"]["C"]["relative"] < 1e-9
    # multiplicative faults: the corrected signs of theta_A2, theta_A5 (and all others) within 2 %
    for name, row in cmp["multiplicative"].items():
        assert row["relative"] < 0.02, name
    # additive fault columns E_f = [0 B], F_f = [I 0] (3.68)
    assert cmp["matrices"]["Ef"]["relative"] < 2e-3 and cmp["matrices"]["Ff"]["max_abs"] < 1e-8


def test_pendulum_linearisation():
    s, m = _model("inverted_pendulum")
    lin = linearise(m)
    A, P = lin["A"], s.plant.A
    nz = P != 0
    rel = np.abs(A - P)[nz] / np.abs(P[nz])
    off = np.zeros_like(P, dtype=bool)
    off[2, 3] = True  # A[3][4] (1-based): printed -0.0082, physics +8.16e-4 (a sign/digit error of (3.66))
    assert np.all(rel[~off[nz]] < 1e-3)
    assert abs(A[2, 3] - 8.16e-4) < 1e-5
    assert np.max(np.abs(A[~nz & ~off])) < 1e-9
    assert np.max(np.abs(lin["B"] - s.plant.B) / np.maximum(np.abs(s.plant.B), 1)) < 1e-3
    assert np.allclose(lin["C"], s.plant.C, atol=1e-9)
    assert np.allclose(lin["Ed"], s.plant.Ed, rtol=1e-3, atol=1e-9)  # friction enters like u (E_d = B)
    assert np.allclose(m.y0, 0) and np.allclose(compare_linearisation(m)["equilibrium_residual"], 0)


# ---- simulation: first order agreement with the linearisation ---------------------------------------

def _setup(spec, gen=None, runs=1, duration=None):
    from fdi_cli.numerics.statespace import SS
    from fdi_cli.simulate.montecarlo import SimulationSetup

    sim = dict(spec.simulation)
    if duration is not None:
        sim["duration"] = duration
    plant = spec.plant
    if gen is None:  # a trivial static generator r = y (discrete: sampled)
        gen = SS(np.zeros((0, 0)), np.zeros((0, plant.ku + plant.m)),
                 np.zeros((plant.m, 0)), np.hstack([np.zeros((plant.m, plant.ku)), np.eye(plant.m)]))
    return SimulationSetup(plant, spec.controller, gen, sim, runs, 1, plant.ts)


def _first_order_errors(name, profile, amplitudes, duration, substeps):
    """max |y_nl − y_lin| for the known input scaled by each amplitude; y_lin from the linearisation."""
    from fdi_cli.simulate.assembly import assemble
    from fdi_cli.simulate.lti import simulate
    from fdi_cli.simulate.nonlinear import prepare, simulate_loop

    spec, model = _model(name)
    lin = linearise(model)
    plant_lin = replace(spec.plant, A=lin["A"], B=lin["B"], C=lin["C"], D=lin["D"])
    setup = _setup(replace(spec, plant=plant_lin), duration=duration)
    t = setup.t
    nasm = prepare(setup, model, substeps=substeps)
    asm = assemble(plant_lin, spec.controller, setup.generator)
    ref_cols = list(range(asm.inputs["ref"].start, asm.inputs["ref"].stop))
    refs = np.stack([a * profile(t) for a in amplitudes])  # one vectorised run per amplitude
    y_nl = simulate_loop(nasm, setup, refs, runs=len(amplitudes))["y"]
    y_lin = simulate(asm.system.columns(ref_cols), refs)[:, :, asm.outputs["y"]]
    return np.abs(y_nl - y_lin).max(axis=(1, 2)), np.abs(y_lin).max(axis=(1, 2))


def test_three_tank_first_order_open_loop():
    prof = lambda t: np.column_stack([np.where(t >= 10, 1.0, 0.0), -np.where(t >= 60, 1.0, 0.0)])  # noqa: E731
    e, y = _first_order_errors("three_tank", prof, [4.0, 2.0, 1.0], 300.0, 2)
    assert np.all(y > 0.5)
    ratio = e[:-1] / e[1:]
    assert np.all((ratio > 3.5) & (ratio < 4.6)), ratio  # quadratic: halving the amplitude quarters the error
    assert e[-1] / y[-1] < 5e-3


def test_pendulum_first_order_closed_loop():
    prof = lambda t: np.sin(2 * np.pi * 0.1 * t)[:, None]  # noqa: E731
    e, y = _first_order_errors("inverted_pendulum", prof, [4.0, 2.0, 1.0], 15.0, 4)
    ratio = e[:-1] / e[1:]
    # at least quadratic: the upright pendulum is symmetric, so the leading mismatch is cubic (~8)
    assert np.all(ratio > 3.5), ratio
    assert e[-1] / y[-1] < 1e-3


# ---- simulation: a linear model written as expressions reproduces the linear simulator -----------------

def _linear_expressions(plant, x0, u0):
    """plant.nonlinear for the linear model itself, in absolute coordinates about (x0, u0); no fault or
    disturbance appears in the expressions, so all of them are injected generically."""
    def lin(row_x, row_u):
        terms = [f"({float(a)!r})*({s} - ({float(x0[j])!r}))" for j, (a, s) in enumerate(zip(row_x, plant.states)) if a]
        terms += [f"({float(b)!r})*({s} - ({float(u0[j])!r}))" for j, (b, s) in enumerate(zip(row_u, plant.inputs))
                  if b]
        return " + ".join(terms) or "0.0"
    dyn = {s: lin(plant.A[i], plant.B[i]) for i, s in enumerate(plant.states)}
    if plant.discrete:
        dyn = {s: f"{float(x0[i])!r} + " + e for i, (s, e) in enumerate(dyn.items())}
    out = {o: "3.0 + " + lin(plant.C[i], plant.D[i]) for i, o in enumerate(plant.outputs)}
    return {"dynamics": dyn, "outputs": out, "operating_point": {"x": list(map(float, x0)), "u": list(map(float, u0))}}


@pytest.mark.parametrize("domain,closed", [("continuous", False), ("continuous", True), ("discrete", False),
                                           ("discrete", True)])
def test_linear_expressions_match_linear_simulator(domain, closed, write_spec):
    from fdi_cli.pipeline import design_one
    from fdi_cli.simulate.montecarlo import fault_free_runs, scenario_runs
    from fdi_cli.simulate.nonlinear import nonlinear_fault_free_runs, nonlinear_scenario_runs

    rng = np.random.default_rng(7 if domain == "continuous" else 8)
    plant = random_plant(rng, n=3, m=2, ku=1, kd=1, kf=3, domain=domain, ts=0.1, bound_kind="peak", bound=0.3,
                         feedthrough=not closed)
    x0, u0 = rng.standard_normal(plant.n), rng.standard_normal(plant.ku)
    extra = {"noise": {"process": {"covariance": (0.01 * np.eye(plant.n)).tolist()},
                       "measurement": {"covariance": (0.001 * np.eye(plant.m)).tolist()}},
             "simulation": {"duration": 6.0, "input": {"kind": "sine", "amplitude": [0.5], "frequency": 0.3},
                            "runs": 4, "seed": 3,
                            "scenarios": [{"name": "s1", "fault": "f1", "start": 2.0, "magnitude": 0.7},
                                          {"name": "s2", "fault": "f2", "start": 2.0, "magnitude": 0.7},
                                          {"name": "s3", "fault": "f3", "shape": "ramp", "start": 1.0,
                                           "slope": 0.4},
                                          {"name": "s4", "fault": "th", "start": 3.0, "magnitude": 0.3}]}}
    d = plant_spec_dict(plant, **extra)
    d["faults"].append({"name": "th", "kind": "multiplicative", "A": (0.1 * rng.standard_normal((3, 3))).tolist(),
                        "B": (0.1 * rng.standard_normal((3, 1))).tolist()})
    if closed:
        d["controller"] = {"A": [[-1.0 if domain == "continuous" else 0.5]], "B": [[0.2, -0.1]], "C": [[0.3]],
                           "D": [[0.1, 0.05]], "feedback": "positive"}
    d["plant"]["nonlinear"] = _linear_expressions(plant, x0, u0)
    spec = load_spec(write_spec(d))
    gen = design_one(spec, spec.designs[0]).result.generator.system
    setup = _setup(spec, gen, runs=4)
    base, asm, exo = fault_free_runs(setup, 1)
    nb, nasm, nexo = nonlinear_fault_free_runs(setup, 1, spec.nonlinear, substeps=10)
    assert np.allclose(nexo.random, exo.random)  # common random numbers with the linear simulator
    tol = 1e-10 if domain == "discrete" else 1e-6
    scale = max(1.0, np.abs(base.r).max())
    assert np.max(np.abs(nb.r - base.r)) < tol * scale
    assert np.max(np.abs(nb.y0 - base.y0)) < tol * max(1.0, np.abs(base.y0).max())
    assert np.max(np.abs(nb.u0 - base.u0)) < tol * max(1.0, np.abs(base.u0).max())
    for sc in spec.simulation["scenarios"]:
        a = scenario_runs(setup, sc, base, asm, exo)
        b = nonlinear_scenario_runs(setup, sc, nb, nasm, nexo)
        assert np.max(np.abs(a.r - b.r)) < tol * max(1.0, np.abs(a.r).max()), sc["name"]


def test_sampled_generator_mode_and_state_limits():
    """'sampled' runs the ZOH-discretised continuous generator on the samples (the on-line form);
    state limits keep the tanks between empty and full."""
    from fdi_cli.pipeline import design_one
    from fdi_cli.simulate.nonlinear import prepare, simulate_loop

    spec, model = _model("three_tank")
    gen = design_one(spec, spec.designs[0]).result.generator.system
    # 120 s: tank 1 is full after ~52 s (the clipping below), the generators' difference is largest at ~1 s
    setup = _setup(spec, gen, duration=120.0)
    t = setup.t
    ref = np.column_stack([60.0 * np.ones_like(t), np.zeros_like(t)])  # pump 1 at ~99 cm^3/s: tank 1 overflows
    out_c = simulate_loop(prepare(setup, model, substeps=5), setup, ref)
    out_s = simulate_loop(prepare(setup, model, generator_mode="sampled", substeps=5), setup, ref)
    x = out_c["x"][0]
    assert x.min() >= 0.0 and x.max() <= 62.0
    assert np.isclose(x[:, 0].max(), 62.0)  # clipped at H_max
    assert np.allclose(out_c["y"], out_s["y"])  # the plant does not depend on the generator
    # the sampled implementation of the continuous generator decouples u only up to O(ts): after the step of
    # 60 cm^3/s it shows a transient the continuous one does not (a real-time artefact; same order as r here)
    diff = np.abs(out_c["r"] - out_s["r"]).max(axis=(0, 2))
    assert 0 < diff.max() < 1.5 * np.max(np.abs(out_c["r"])) and diff[1] > 0.02
    # both pumps off from 2 cm: the tanks empty and the levels never go negative
    low = replace(spec, plant=replace(spec.plant, x0=np.full(3, 2.0) - model.x0))
    setup = _setup(low, gen, duration=200.0)  # empty (below 1e-5 cm) after ~150 s
    t = setup.t
    x = simulate_loop(prepare(setup, model), setup, -np.ones((t.size, 1)) * model.u0)["x"][0]
    assert x.min() >= 0.0 and np.all(x[-1] < 1e-3)


def test_leak_acts_fully_in_the_nonlinear_plant():
    """theta_A1 = 0.02 cm^2: the nonlinear leak drains ~6 cm^3/s (the constant part theta sqrt(2 g h0) that the
    linear model (3.68) lacks), so level 1 drops by several cm; the linear θ·ΔA model barely moves."""
    from fdi_cli.simulate.montecarlo import fault_free_runs, scenario_runs
    from fdi_cli.simulate.nonlinear import nonlinear_fault_free_runs, nonlinear_scenario_runs

    spec, model = _model("three_tank")
    plant = replace(spec.plant, Qw=None, Rv=None, Bw=None, disturbances=(), Ed=np.zeros((3, 0)), Fd=np.zeros((3, 0)))
    setup = _setup(replace(spec, plant=plant), duration=300.0)
    sc = {"name": "leak", "fault": "theta_A1", "shape": "step", "start": 10.0, "magnitude": 0.02}
    base, asm, exo = fault_free_runs(setup, 1)
    nb, nasm, nexo = nonlinear_fault_free_runs(setup, 1, spec.nonlinear)
    lin = scenario_runs(setup, sc, base, asm, exo).y0 - base.y0
    nl = nonlinear_scenario_runs(setup, sc, nb, nasm, nexo).y0 - nb.y0
    assert nl[-1, 0] < -3.0 and abs(lin[-1, 0]) < 0.5


def test_pendulum_digital_controller_close_to_continuous():
    """controller_mode='zoh' (ZOH-discretised controller at ts = 0.03 s, u held): the loop stays stable and
    tracks like the continuous controller (Ding 2008, Sec. 3.7.2, eqs. 3.62-3.63)."""
    from fdi_cli.simulate.nonlinear import prepare, simulate_loop

    spec, model = _model("inverted_pendulum")
    setup = _setup(spec, duration=20.0)
    ref = np.sin(2 * np.pi * 0.05 * setup.t)[:, None]
    y_c = simulate_loop(prepare(setup, model), setup, ref)["y"][0]
    y_z = simulate_loop(prepare(setup, model, controller_mode="zoh"), setup, ref)["y"][0]
    assert np.max(np.abs(y_z[:, 0] - y_c[:, 0])) < 0.1 * np.max(np.abs(y_c[:, 0]))
    assert np.max(np.abs(y_z[-50:, 1])) < 0.1  # the pendulum stays upright
