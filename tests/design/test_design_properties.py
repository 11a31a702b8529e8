"""The spine's promises for the fdf (Ding 2008, Sec. 5.4) and parity (Sec. 5.6, realised by Thm 5.12)
designs, checked on seeded random plants with an independent composition of the exported
generator (A, B, C, D) from [u; y] to r with the plant (DESIGN §3, §6, §7):

* R_u = G_r,u + G_r,y G_yu ≡ 0 (the known input is decoupled exactly; relative to ‖G_r,y‖ ‖G_yu‖);
* the generator is stable;
* every fault with G_yf ≠ 0 reaches r (R_f ≠ 0).

Plus: the parity residual equals v_s (y_s − H_u,s u_s) on a simulated window (digest §5.L, eq. 5.104
with g = 0: dead-beat, wG^s = 0), and fdf with `poles` places eig(A − LC) where requested.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import dump_spec, plant_spec_dict, random_plant
from scipy.linalg import expm

from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.options import validate_options

N_PLANTS = 50
RTOL_U = 1e-9  # the brief / pipeline.U_DECOUPLING_RTOL


# ---- independent helpers (no fdi_cli numerics) ------------------------------------------------

def zoh_by_expm(A, B, ts):
    """ZOH discretisation: expm([[A, B], [0, 0]] ts) = [[Ad, Bd], [0, I]]."""
    n, k = A.shape[0], B.shape[1]
    M = np.zeros((n + k, n + k))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * ts)
    return E[:n, :n], E[:n, n:]


def tf_at(A, B, C, D, p):
    """C (pI − A)^-1 B + D at one complex point."""
    if A.shape[0] == 0:
        return D.astype(complex)
    return C @ np.linalg.solve(p * np.eye(A.shape[0]) - A, B) + D


def plant_in_generator_domain(plant, gen_ts):
    """(A, [B Ef], C, [D Ff]) of the plant in the generator's time domain."""
    Ball = np.hstack([plant.B, plant.Ef])
    Dall = np.hstack([plant.D, plant.Ff])
    A = plant.A
    if gen_ts is not None and plant.domain == "continuous":
        A, Ball = zoh_by_expm(plant.A, Ball, gen_ts)
    return A, Ball, plant.C, Dall


def compose(plant_abcd, gen_abcd, ku):
    """Series composition: plant inputs [u; f] → y; generator [u; y] → r. Returns [u; f] → r."""
    A, B, C, D = plant_abcd
    Ag, Bg, Cg, Dg = gen_abcd
    Bgu, Bgy, Dgu, Dgy = Bg[:, :ku], Bg[:, ku:], Dg[:, :ku], Dg[:, ku:]
    n, ng = A.shape[0], Ag.shape[0]
    k = B.shape[1]
    Ac = np.block([[A, np.zeros((n, ng))], [Bgy @ C, Ag]])
    Ein = np.zeros((ku, k))
    Ein[:, :ku] = np.eye(ku)
    Bc = np.vstack([B, Bgu @ Ein + Bgy @ D])
    Cc = np.hstack([Dgy @ C, Cg])
    Dc = Dgu @ Ein + Dgy @ D
    return Ac, Bc, Cc, Dc


def sample_points(rng, A, discrete, k=6):
    """Random complex test points, away from the poles (scale from A's spectrum)."""
    if discrete:
        return np.exp(1j * rng.uniform(0.05, np.pi - 0.05, k)) * rng.uniform(0.7, 1.3, k)
    mags = np.abs(np.linalg.eigvals(A)) if A.size else np.array([1.0])
    sc = float(np.median(mags[mags > 0])) if np.any(mags > 0) else 1.0
    return sc * rng.uniform(0.1, 10, k) * np.exp(1j * rng.uniform(0.1, np.pi - 0.1, k))


def check_promises(plant, gen_abcd, gen_ts, rng):
    """R_u ≈ 0 (relative), generator stable, R_f ≠ 0 for every fault with G_yf ≠ 0."""
    Ag, Bg, Cg, Dg = gen_abcd
    ku = plant.ku
    lam = np.linalg.eigvals(Ag) if Ag.size else np.zeros(0)
    if gen_ts is None:
        assert np.all(lam.real < 0), f"generator unstable: {lam}"
    else:
        assert np.all(np.abs(lam) < 1), f"generator unstable: {np.abs(lam)}"
    pa = plant_in_generator_domain(plant, gen_ts)
    A, B, C, D = pa
    comp = compose(pa, gen_abcd, ku)
    pts = sample_points(rng, A, gen_ts is not None)
    worst = 0.0
    fault_seen = np.zeros(plant.kf, bool)
    fault_exists = np.zeros(plant.kf, bool)
    for p in pts:
        R = tf_at(*comp, p)
        G = tf_at(A, B, C, D, p)
        Ry = tf_at(Ag, Bg[:, ku:], Cg, Dg[:, ku:], p)
        Ru = R[:, :ku]
        if ku:
            rel = np.linalg.norm(Ru, 2) / (np.linalg.norm(Ry, 2) * np.linalg.norm(G[:, :ku], 2))
            worst = max(worst, rel)
        for j in range(plant.kf):
            gyf = np.linalg.norm(G[:, ku + j])
            if gyf > 1e-8 * max(np.linalg.norm(G), 1e-300):
                fault_exists[j] = True
                # R_f = R_y G_yf; its size relative to ‖R_y‖ ‖G_yf‖
                if np.linalg.norm(R[:, ku + j]) > 1e-6 * np.linalg.norm(Ry, 2) * gyf:
                    fault_seen[j] = True
    assert worst <= RTOL_U, f"known input not decoupled: relative ‖R_u‖ = {worst:.3e}"
    missing = [plant.faults[j].name for j in range(plant.kf) if fault_exists[j] and not fault_seen[j]]
    assert not missing, f"faults with G_yf ≠ 0 not seen by r: {missing}"
    return worst


def plant_cases():
    """50 (seed, n, m, ku, domain, stable, feedthrough) cases: n = 2..8, m = 1..4, both domains."""
    out = []
    r = np.random.default_rng(5)
    for i in range(N_PLANTS):
        n = 2 + i % 7
        m = 1 + (i // 7) % 4
        ku = int(r.integers(0, 3)) if i % 10 else 0
        domain = "discrete" if i % 2 else "continuous"
        stable = bool(i % 5)  # every fifth plant has an unstable mode
        out.append((1000 + i, n, m, ku, domain, stable, bool(i % 3 == 0)))
    return out


CASES = plant_cases()


def _design(method, plant, options=None):
    m = get_method(method)
    opts = validate_options(m.options, options or {}, "design", None)
    g = m.design(plant, opts).generator
    s = g.system
    return (s.A, s.B, s.C, s.D), s.ts, g


@pytest.mark.parametrize("method", ["fdf", "parity"])
def test_random_plants_direct(method):
    """50 random plants per method, design(plant, validated options) directly."""
    failures, refused = [], []
    for seed, n, m, ku, domain, stable, ft in CASES:
        rng = np.random.default_rng(seed)
        plant = random_plant(rng, n, m, ku, kd=1, kf=3, domain=domain, ts=0.1, stable=stable, feedthrough=ft)
        try:
            abcd, ts, g = _design(method, plant)
        except MethodNotApplicable as exc:
            # parity relations of order s >= 7 on one output with sampled poles clustered near z = 1
            # are numerically ill-posed (cond(H_o,s) ~ 1e10): the method must refuse (exit 3) with the
            # reason rather than return a generator that does not decouple u
            assert method == "parity" and m == 1 and n >= 7, f"seed={seed}: unexpected refusal: {exc}"
            assert "decouples the known input" in str(exc)
            refused.append(seed)
            continue
        if method == "fdf":
            # the fdf generator is in the plant's domain (DESIGN §3)
            assert (ts is None) == (domain == "continuous")
            assert g.order == n
        else:
            assert ts == pytest.approx(0.1)  # parity is discrete with the spec's ts
        try:
            check_promises(plant, abcd, ts, rng)
        except AssertionError as exc:
            failures.append(f"seed={seed} n={n} m={m} ku={ku} {domain} stable={stable} order={g.order}: "
                            f"{str(exc).splitlines()[0]}")
    assert not failures, f"{len(failures)} of {len(CASES)} plants break a promise:\n" + "\n".join(failures)
    assert len(refused) <= 2, f"parity refused too many plants: {refused}"


@pytest.mark.parametrize("method", ["fdf", "parity"])
def test_random_plants_through_yaml_design_one(method, tmp_path):
    """The `fdi export` path: spec written as YAML, loaded, pipeline.design_one(...)."""
    from fdi_cli.pipeline import design_one
    from fdi_cli.spec import load_spec

    failures = []
    for seed, n, m, ku, domain, stable, ft in CASES[::5]:
        rng = np.random.default_rng(seed)
        plant = random_plant(rng, n, m, ku, kd=1, kf=3, domain=domain, ts=0.1, stable=stable, feedthrough=ft)
        path = dump_spec(plant_spec_dict(plant, f"p{seed}", method), tmp_path / f"p{seed}.yaml")
        spec = load_spec(path)
        # the loader rebuilt the same matrices
        for key in ("A", "B", "C", "D", "Ed", "Fd", "Ef", "Ff"):
            np.testing.assert_array_equal(getattr(spec.plant, key), getattr(plant, key), err_msg=key)
        try:
            d = design_one(spec, spec.designs[0], method, {})
            s = d.result.generator.system
            check_promises(spec.plant, (s.A, s.B, s.C, s.D), s.ts, rng)
        except Exception as exc:  # NumericsError from design_one's own check, or a broken promise
            failures.append(f"seed={seed} n={n} m={m} ku={ku} {domain}: {type(exc).__name__}: {exc}")
    assert not failures, "\n".join(failures)


def test_parity_residual_equals_parity_relation():
    """Ding 2008, eq. (5.88)/(5.104) with g = 0: r(k) = v_s (y_s(k) − H_u,s u_s(k)) for k ≥ s, exactly
    (dead-beat observer, w G^s = 0), from a simulated window of a random discrete plant."""
    for seed in range(6):
        rng = np.random.default_rng(300 + seed)
        n, m, ku = 2 + seed, 1 + seed % 3, 1 + seed % 2
        plant = random_plant(rng, n, m, ku, kd=0, kf=0, domain="discrete", ts=0.1, feedthrough=True)
        abcd, ts, g = _design("parity", plant)
        Vs = g.matrices["parity_vectors"]
        s = Vs.shape[1] // m - 1
        A, B, C, D = plant.A, plant.B, plant.C, plant.D
        # own H_o,s and H_u,s (digest §0)
        Ho = np.vstack([C @ np.linalg.matrix_power(A, i) for i in range(s + 1)])
        Hu = np.zeros(((s + 1) * m, (s + 1) * ku))
        for i in range(s + 1):
            for j in range(i + 1):
                blk = D if i == j else C @ np.linalg.matrix_power(A, i - j - 1) @ B
                Hu[i * m:(i + 1) * m, j * ku:(j + 1) * ku] = blk
        assert np.linalg.norm(Vs @ Ho) <= 1e-9 * np.linalg.norm(Vs) * np.linalg.norm(Ho)
        # simulate the plant from a random initial state and the generator from rest
        N = s + 25
        u = rng.standard_normal((N, ku))
        x = rng.standard_normal(n)
        y = np.zeros((N, m))
        for k in range(N):
            y[k] = C @ x + D @ u[k]
            x = A @ x + B @ u[k]
        Ag, Bg, Cg, Dg = abcd
        z = np.zeros(Ag.shape[0])
        r = np.zeros((N, Cg.shape[0]))
        for k in range(N):
            uy = np.concatenate([u[k], y[k]])
            r[k] = Cg @ z + Dg @ uy
            z = Ag @ z + Bg @ uy
        for k in range(s, N):
            ys = y[k - s:k + 1].reshape(-1)  # oldest first
            us = u[k - s:k + 1].reshape(-1)
            want = Vs @ (ys - Hu @ us)
            scale = np.linalg.norm(Vs, 2) * (np.linalg.norm(ys) + np.linalg.norm(Hu, 2) * np.linalg.norm(us))
            assert np.linalg.norm(r[k] - want) <= 1e-9 * scale, (seed, k)


@pytest.mark.parametrize("domain", ["continuous", "discrete"])
def test_fdf_places_requested_poles(domain):
    for seed in range(8):
        rng = np.random.default_rng(700 + seed)
        n, m = 2 + seed % 5, 1 + seed % 3
        plant = random_plant(rng, n, m, 1, kd=0, kf=1, domain=domain, ts=0.1)
        if domain == "continuous":
            poles = list(-np.linspace(1.0, 3.0, n))
            if n >= 3:
                poles[:2] = [-1.5 + 0.7j, -1.5 - 0.7j]
        else:
            poles = list(np.linspace(0.1, 0.6, n))
            if n >= 3:
                poles[:2] = [0.3 + 0.2j, 0.3 - 0.2j]
        # option syntax: numbers, or texts like "-1.5+0.7j" for complex poles
        opt_poles = [float(np.real(p)) if np.isreal(p) else f"{p.real}{p.imag:+}j" for p in poles]
        abcd, ts, g = _design("fdf", plant, {"poles": opt_poles})
        L = g.matrices["L"]
        got = np.sort_complex(np.linalg.eigvals(plant.A - L @ plant.C))
        want = np.sort_complex(np.array(poles, dtype=complex))
        np.testing.assert_allclose(got, want, atol=1e-6 * np.abs(want).max())
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(abcd[0])), want, atol=1e-6 * np.abs(want).max())


# ---- fdi export --json on the five benchmarks ---------------------------------------------------

BENCHMARKS = ["dc_motor", "inverted_pendulum", "three_tank", "vehicle_lateral", "ehsa"]
EXPORT_KEYS = {"method", "domain", "ts", "inputs", "outputs", "A", "B", "C", "D"}  # DESIGN §6


@pytest.mark.parametrize("bench", BENCHMARKS)
def test_export_json_contract_and_decoupling(bench):
    from click.testing import CliRunner

    from fdi_cli.cli import main
    from fdi_cli.spec import load_spec

    res = CliRunner().invoke(main, ["export", bench, "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert EXPORT_KEYS <= set(data), f"missing keys {EXPORT_KEYS - set(data)}"
    spec = load_spec(bench)
    plant = spec.plant
    assert data["inputs"] == list(plant.inputs) + list(plant.outputs)
    ng = len(data["A"])
    A = np.array(data["A"], float).reshape(ng, ng)
    B = np.array(data["B"], float).reshape(ng, len(data["inputs"]))
    C = np.array(data["C"], float).reshape(len(data["outputs"]), ng)
    D = np.array(data["D"], float).reshape(len(data["outputs"]), len(data["inputs"]))
    assert data["domain"] in ("continuous", "discrete")
    assert (data["ts"] is None) == (data["domain"] == "continuous")
    assert len(data["outputs"]) == C.shape[0]
    # R_u ≈ 0 from the JSON alone (+ the plant), own composition. For EHSA (|A| ~ 5e12) use the
    # same relative measure as the pipeline.
    rng = np.random.default_rng(1)
    pa = plant_in_generator_domain(plant, data["ts"])
    Ap, Bp, Cp, Dp = pa
    ku = plant.ku
    comp = compose(pa, (A, B, C, D), ku)
    worst = 0.0
    for p in sample_points(rng, Ap, data["ts"] is not None):
        Ru = tf_at(*comp, p)[:, :ku]
        G = tf_at(Ap, Bp[:, :ku], Cp, Dp[:, :ku], p)
        Ry = tf_at(A, B[:, ku:], C, D[:, ku:], p)
        worst = max(worst, np.linalg.norm(Ru, 2) / (np.linalg.norm(Ry, 2) * np.linalg.norm(G, 2)))
    assert worst <= 1e-7, f"{bench}: relative ‖R_u‖ = {worst:.2e}"
