"""Plants a user could bring, and the same plant written another way (issues #16, #21).

Seeded random specs (:func:`user_spec`): continuous and discrete, stable or open-loop unstable with a declared
stabilising observer-based controller, with and without bounded disturbances and measurement/process noise,
2–8 states, 1–4 outputs, 1–3 faults of actuator, sensor or process kind, a step scenario per fault, requirements
declared on about half of them. For each:

(a) the same plant in a random state similarity x = T z (cond T ≤ 20) with the outputs rescaled y → S y
    (S diagonal, 1e-3 … 1e3; a sensor fault's magnitude, the measurement noise covariance and the controller's
    input matrices scaled with it, :func:`transformed`) gives the same applicable methods, the same structural
    verdicts (every boolean and signature of ``fdi check --json``) and, for the default design and a few other
    applicable methods, the same per-scenario verdict — a flip is allowed only when it is within Monte Carlo
    noise of the decision (:func:`_near_margin`) — a FAR within noise (neither compared when a threshold is at
    rounding level: the result warns that its FAR and verdicts rest on exact decoupling), and an exported generator whose
    R_u (and R_d, where the design claims exact decoupling) composed here with numpy is ≈ 0 relative;
(b) every applicable method through the Python API (``fdi_cli.design``) ends with a result or an
    :class:`~fdi_cli.errors.FdiError`, and through the CLI with a documented exit code and no traceback;
(c) a scenario reported "detected" has its FDR above the FAR of its own result, and a result without declared
    requirements says so;
(d) every applicable method's default generator, one rewrite at a time (a random similarity, a diagonal state scaling
    1e-3 … 1e3, output units), has the same fault and disturbance responses up to an orthogonal factor per residual
    group, except the methods of :data:`WRITING_DEPENDENT` (measured, and shown to differ).

Counts scale with ``FDI_SLOW_BUDGET`` (tests/budget.py).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from budget import SLOW, scaled
from conftest import plant_spec_dict, random_plant
from scipy.signal import place_poles

KINDS = ("sensor", "actuator", "process")


def _controller(plant, rng) -> dict:
    """An observer-based state feedback u = −K x̂ + w (positive-feedback form of the spec's ``controller``),
    poles placed well inside the stability region."""
    n = plant.n
    if plant.domain == "discrete":
        pk, pl = rng.uniform(0.2, 0.6, n), rng.uniform(0.1, 0.5, n)
    else:
        pk, pl = -rng.uniform(1.0, 3.0, n), -rng.uniform(3.0, 6.0, n)
    K = place_poles(plant.A, plant.B, np.sort(pk)).gain_matrix
    L = place_poles(plant.A.T, plant.C.T, np.sort(pl)).gain_matrix.T
    Ac = plant.A - plant.B @ K - L @ plant.C + L @ plant.D @ K
    return {"feedback": "positive", "A": Ac.tolist(), "B": L.tolist(), "C": (-K).tolist(),
            "D": np.zeros((plant.ku, plant.m)).tolist(), "Bw": (plant.B - L @ plant.D).tolist(),
            "Dw": np.eye(plant.ku).tolist()}


def user_spec(seed: int) -> tuple[dict, dict]:
    """A random spec a user could write, and what it is (for the failure messages)."""
    rng = np.random.default_rng(seed)
    domain = str(rng.choice(["continuous", "discrete"]))
    n, m, ku, kd, kf = (int(rng.integers(2, 9)), int(rng.integers(1, 5)), int(rng.integers(1, 3)),
                        int(rng.integers(0, 3)), int(rng.integers(1, 4)))
    noise = kd == 0 or rng.random() < 0.3
    stable = rng.random() < 0.7
    kinds = [str(k) for k in rng.choice(KINDS, kf)]
    plant = random_plant(rng, n=n, m=m, ku=ku, kd=kd, kf=kf, domain=domain, ts=0.1, stable=stable,
                         feedthrough=bool(rng.random() < 0.3) and stable, bound_kind=str(rng.choice(["l2", "peak"])),
                         bound=float(rng.uniform(0.1, 1.0)), fault_kinds=kinds)
    sections = {"evaluation": {"function": "rms", "window": 1.0,
                               "threshold": {"method": "simulation", "far": 0.05} if noise else {"method": "norm"}},
                "simulation": {"duration": 10.0, "runs": 40, "seed": int(seed % 1000),
                               "input": {"kind": "sine", "amplitude": [1.0] * ku, "frequency": 0.2},
                               "scenarios": [{"name": f"s_{f.name}", "fault": f.name, "shape": "step", "start": 5.0,
                                              "magnitude": float(10 ** rng.uniform(-1, 1.5))}
                                             for f in plant.faults]}}
    if noise:
        q = int(rng.integers(1, n + 1))
        sections["noise"] = {"process": {"B": (0.3 * rng.standard_normal((n, q))).tolist(),
                                         "covariance": np.eye(q).tolist()},
                             "measurement": {"covariance": np.diag(rng.uniform(0.01, 0.1, m)).tolist()}}
    if not stable:
        sections["controller"] = _controller(plant, rng)
    if rng.random() < 0.5:
        sections["requirements"] = {"far": 0.1, "fdr": 0.5}
    spec = plant_spec_dict(plant, f"user{seed}", None, **sections)
    info = {"seed": seed, "domain": domain, "n": n, "m": m, "ku": ku, "kd": kd, "faults": kinds, "noise": noise,
            "stable": stable}
    return spec, info


def _similarity(n: int, rng) -> np.ndarray:
    """T = U Σ Vᵀ with U, V random orthogonal and cond T = Σ_max / Σ_min ≤ 20."""
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return U @ np.diag(10 ** rng.uniform(0.0, math.log10(20.0), n)) @ V.T


def _output_scales(m: int, rng) -> np.ndarray:
    """Diagonal of S: 1e-3 and 1e3 among them (m ≥ 2), the others log-uniform in between."""
    s = 10 ** rng.uniform(-3, 3, m)
    if m >= 2:
        s[:2] = 1e-3, 1e3
    return rng.permutation(s)


def _state_scales(n: int, rng) -> np.ndarray:
    """A badly conditioned diagonal state scaling: 1e-3 and 1e3 among the entries (n ≥ 2), the others log-uniform
    in between (cond T = 1e6: states written in units a million apart)."""
    return np.diag(_output_scales(n, rng))


def transformed(spec: dict, seed: int, states: bool | str = True,
                outputs: bool = True) -> tuple[dict, np.ndarray, np.ndarray]:
    """The same plant with x = T z and y → S y: A' = T⁻¹AT, every state column T⁻¹(·), every output row S(·);
    a sensor fault's magnitude, the measurement noise covariance (S Σ S) and the controller's matrices from y
    (B_c S⁻¹, D_c S⁻¹) follow, so the signals and the faults are those of the original plant. ``states`` /
    ``outputs`` False: T = I / S = I (one of the two changes alone); ``states="diagonal"``: T the diagonal scaling
    of :func:`_state_scales` instead of the random similarity."""
    rng = np.random.default_rng(10_000 + seed)
    out = copy.deepcopy(spec)
    p = out["plant"]
    A = np.asarray(p["A"], float)
    n, m = A.shape[0], len(p["C"])
    T, S = _similarity(n, rng), _output_scales(m, rng)
    if states == "diagonal":
        T = _state_scales(n, rng)
    T, S = (T if states else np.eye(n)), (S if outputs else np.ones(m))
    Ti = np.linalg.inv(T)

    def col(M):
        return (Ti @ np.asarray(M, float).reshape(n, -1)).tolist()

    def row(M):
        return (S[:, None] * np.asarray(M, float).reshape(m, -1)).tolist()

    p["A"], p["B"], p["C"], p["D"] = (Ti @ A @ T).tolist(), col(p["B"]), row(np.asarray(p["C"]) @ T), row(p["D"])
    for d in out["disturbances"]:
        d["B"], d["D"] = col(d["B"]), row(d["D"])
    gain = {}
    for f in out["faults"]:
        if f["kind"] == "process":
            f["B"], f["D"] = col(f["B"]), row(f["D"])
        elif f["kind"] == "sensor":
            gain[f["name"]] = float(S[p["outputs"].index(f["output"])])
    for sc in out["simulation"]["scenarios"]:
        sc["magnitude"] *= gain.get(sc["fault"], 1.0)
    if "noise" in out:
        out["noise"]["process"]["B"] = col(out["noise"]["process"]["B"])
        cov = np.asarray(out["noise"]["measurement"]["covariance"], float)
        out["noise"]["measurement"]["covariance"] = (S[:, None] * cov * S[None, :]).tolist()
    if "controller" in out:
        c = out["controller"]
        c["B"], c["D"] = (np.asarray(c["B"]) / S).tolist(), (np.asarray(c["D"]) / S).tolist()
    out["name"] = spec["name"] + "_t"
    return out, T, S


# ---- what must not change --------------------------------------------------------------------------

def structural_verdicts(doc, path: str = "") -> dict:
    """Every boolean, string, integer and list of those in ``fdi check --json`` (ranks, signatures, verdicts),
    by path; floats (singular values, test points, eigenvalues) are realisation-dependent and left out."""
    out = {}
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k != "spec":
                out.update(structural_verdicts(v, f"{path}.{k}"))
    elif isinstance(doc, list) and all(isinstance(x, str | bool | int) and not isinstance(x, float) for x in doc):
        out[path] = tuple(doc)
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.update(structural_verdicts(v, f"{path}[{i}]"))
    elif doc is None or isinstance(doc, str | bool | int):
        out[path] = doc
    return out


def _fisher_boundary(far_runs: int, runs: int, level: float) -> int:
    """The fewest detected runs out of ``runs`` that the one-sided Fisher exact test at ``level`` calls above
    ``far_runs`` false-alarm runs out of ``runs`` (the verdict's rule, README "Verdicts")."""
    from scipy.stats import fisher_exact

    for k in range(runs + 1):
        if fisher_exact([[k, runs - k], [far_runs, runs - far_runs]], alternative="greater")[1] < level:
            return k
    return runs + 1


def _near_margin(v: dict, runs: int) -> bool:
    """A verdict within Monte Carlo noise of its decision: the detected share lies within 3 binomial standard
    deviations (σ = √(p(1−p)/N) at the boundary p, at least 1/N) of the boundary share of the Fisher test at
    the run's own FAR. Only such a verdict may differ between two writings of one plant."""
    n = v["runs_counted"]
    if n == 0:
        return True
    k = _fisher_boundary(int(round(v["far"] * runs)), n, v["level"]) / n
    sigma = max(math.sqrt(k * (1 - k) / n), 1 / n)
    return abs(v["fdr"] - k) <= 3 * sigma


def _far_noise(a: float, b: float, runs: int) -> bool:
    """Two FARs over ``runs`` runs each agree within noise: |a − b| ≤ 4 σ of their difference (pooled p, at
    least 1/N) plus 1/N."""
    p = max((a + b) / 2, 1 / runs)
    return abs(a - b) <= 4 * math.sqrt(2 * p * (1 - p) / runs) + 1 / runs


RTOL_U = 1e-8  #: ‖R_u(p)‖ ≤ RTOL_U ‖G_r,y(p)‖ ‖G_y,u(p)‖ (as tests/test_method_contract.py)
RTOL_D = 1e-7  #: the same for R_d of a design that claims exact decoupling (Rd_relative ≤ 1e-8)


def _tf(A, B, C, D, p):
    return C @ np.linalg.solve(p * np.eye(A.shape[0]) - A, B) + D if A.shape[0] else D.astype(complex)


def _in_generator_domain(plant, B: np.ndarray, gen: dict) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the plant in the generator's domain: ZOH-sampled by ``expm`` at the generator's ts when the
    generator is discrete and the plant continuous (a parity or Kalman design of a continuous plant), else as given."""
    from scipy.linalg import expm

    A = plant.A
    if gen["domain"] != "continuous" and plant.domain == "continuous":
        n, k = B.shape
        M = np.zeros((n + k, n + k))
        M[:n, :n], M[:n, n:] = A, B
        E = expm(M * float(gen["ts"]))
        A, B = E[:n, :n], E[:n, n:]
    return A, B


def decoupling_residuals(plant, gen: dict, points: int = 6, seed: int = 0) -> tuple[float, float]:
    """(max relative ‖R_u‖, max relative ‖R_d‖) of the exported generator [u; y] → r composed here with the
    plant (ZOH-sampled by ``expm`` when the generator is discrete and the plant continuous) at points on and
    off the stability boundary: R_u = G_r,u + G_r,y G_y,u, R_d = G_r,y G_y,d, each relative to
    ‖G_r,y‖ ‖G_y,·‖."""
    discrete = gen["domain"] != "continuous"
    A, B = _in_generator_domain(plant, np.hstack([plant.B, plant.Ed]), gen)
    D = np.hstack([plant.D, plant.Fd])
    ng, ni, no = len(gen["A"]), len(gen["inputs"]), len(gen["outputs"])
    Ag, Bg = np.asarray(gen["A"], float).reshape(ng, ng), np.asarray(gen["B"], float).reshape(ng, ni)
    Cg, Dg = np.asarray(gen["C"], float).reshape(no, ng), np.asarray(gen["D"], float).reshape(no, ni)
    rng = np.random.default_rng(seed)
    if discrete:
        pts = np.concatenate([np.exp(1j * rng.uniform(0.01, math.pi, points)),
                              rng.uniform(0.6, 1.4, points) * np.exp(1j * rng.uniform(0.1, 3.0, points))])
    else:
        pts = np.concatenate([1j * 10 ** rng.uniform(-2, 2, points),
                              10 ** rng.uniform(-1, 1, points) * np.exp(1j * rng.uniform(0.2, 2.9, points))])
    ku, worst_u, worst_d = plant.ku, 0.0, 0.0
    for p in pts:
        Gr, G = _tf(Ag, Bg, Cg, Dg, p), _tf(A, B, plant.C, D, p)
        Gry = Gr[:, ku:]
        ny = np.linalg.norm(Gry, 2)
        Ru = Gr[:, :ku] + Gry @ G[:, :ku]
        worst_u = max(worst_u, np.linalg.norm(Ru, 2) / max(ny * np.linalg.norm(G[:, :ku], 2), 1e-300))
        if plant.kd:
            Rd = Gry @ G[:, ku:]
            worst_d = max(worst_d, np.linalg.norm(Rd, 2) / max(ny * np.linalg.norm(G[:, ku:], 2), 1e-300))
    return float(worst_u), float(worst_d)


# ---- the tests -------------------------------------------------------------------------------------

RUNS = 40
PLANTS = [101 + 7 * i for i in range(scaled(2, 1))]  #: seeds of the invariance cases
CLEAN = [203 + 11 * i for i in range(scaled(2, 1))]  #: seeds of the every-method cases
OTHER_METHODS = 3  #: applicable methods designed besides the default, per plant
#: left out below the full budget: LMI-based or long designs (10–100 s on an 8-state plant)
LMI_OR_LONG = frozenset({"hinf-fi", "unified-general", "integrated", "fid-optimal", "isolation-freq", "gos"})


def _outcome(spec, method):
    """A design result, or the FdiError it ends in; any other exception propagates (a failure)."""
    import fdi_cli as fdi
    from fdi_cli.errors import FdiError

    try:
        return fdi.design(spec, method=method, runs=RUNS)
    except FdiError as exc:
        return exc


def _own_promises(res, what: str) -> None:
    """(c) in one result: "detected" only with the FDR above the result's own FAR; no declared requirement,
    and the status says so (``requirements_met`` is then vacuously true: docs/contract.rst, "true when every
    item is met")."""
    from fdi_cli.report.status import requirement_status

    j = res.json
    for name, v in res.verdicts.items():
        if v["verdict"] == "detected":
            assert v["fdr"] > j["assessment"]["far"], f"{what}: {name} 'detected' with FDR {v['fdr']} ≤ FAR {res.far}"
    if not j["requirements_declared"]:
        assert "no requirements declared" in requirement_status(j), f"{what}: {requirement_status(j)!r}"


def _generator_promises(res, what: str) -> None:
    """The exported generator composed here: R_u ≈ 0, and R_d ≈ 0 where the design claims exact decoupling."""
    from fdi_cli.api import exported

    spec = res.outcome.spec
    gen = exported(spec, res.outcome.primary)
    ru, rd = decoupling_residuals(spec.plant, gen)
    assert ru <= RTOL_U, f"{what}: known input not decoupled, relative ‖R_u‖ = {ru:.2e} > {RTOL_U:g}"
    claimed = res.json["design"]["indices"].get("Rd_relative")
    if isinstance(claimed, float) and claimed <= 1e-8:
        assert rd <= RTOL_D, f"{what}: claims Rd_relative = {claimed:.1e}, composed relative ‖R_d‖ = {rd:.2e}"


def _methods(spec_a, seed: int) -> list:
    """The default design (None) and OTHER_METHODS applicable non-expensive detection methods, seeded."""
    from fdi_cli.design.registry import candidate_methods

    names = [m.name for m in candidate_methods(spec_a.plant) if SLOW >= 1 or m.name not in LMI_OR_LONG]
    rng = np.random.default_rng(seed)
    return [None] + [str(x) for x in rng.choice(names, min(OTHER_METHODS, len(names)), replace=False)]


def _writings(seed: int):
    """(spec dict, its other writing, a description with T and S)."""
    spec, info = user_spec(seed)
    other, T, S = transformed(spec, seed)
    return spec, other, f"{info}, cond T = {np.linalg.cond(T):.1f}, S = {np.array2string(S, precision=2)}"


@pytest.mark.slow
@pytest.mark.parametrize("seed", PLANTS)
def test_same_plant_written_another_way_has_the_same_structure(seed):
    """(a) x = T z, y → S y: the same applicable methods and the same ``fdi check --json`` verdicts."""
    import fdi_cli as fdi
    from fdi_cli.design.registry import applicable_methods

    spec, other, where = _writings(seed)
    a, b = fdi.load_spec(spec), fdi.load_spec(other)
    assert [m.name for m in applicable_methods(a.plant)] == [m.name for m in applicable_methods(b.plant)], where
    ca, cb = structural_verdicts(fdi.check(a)), structural_verdicts(fdi.check(b))
    diff = {k: (ca.get(k), cb.get(k)) for k in set(ca) | set(cb) if ca.get(k) != cb.get(k)}
    assert not diff, f"{where}: fdi check differs: {diff}"


def same_verdicts(seed: int, method: str | None) -> None:
    """(a) for one design of both writings, and (c) in each result: see the module docstring."""
    from fdi_cli.errors import NumericsError

    spec, other, where = _writings(seed)
    what = f"{method or 'default design'} on {where}"
    ra, rb = _outcome(spec, method), _outcome(other, method)
    if isinstance(ra, Exception) or isinstance(rb, Exception):
        # a solver that fails on one writing (NumericsError, exit 3) is honest; a refusal is structural
        assert type(ra) is type(rb) or NumericsError in (type(ra), type(rb)), f"{what}: {ra!r} vs {rb!r}"
        return
    for r in (ra, rb):
        _own_promises(r, what)
        _generator_promises(r, what)
    if any((r.json.get("threshold") or {}).get("at_rounding_level") for r in (ra, rb)):
        return  # FAR and verdicts rest on floating-point rounding (warned in the result, README "Verdicts")
    assert _far_noise(ra.far, rb.far, RUNS), f"{what}: FAR {ra.far} vs {rb.far}"
    for name, va in ra.verdicts.items():
        vb = rb.verdicts[name]
        assert va["verdict"] == vb["verdict"] or (_near_margin(va, RUNS) and _near_margin(vb, RUNS)), (
            f"{what} ({ra.method} / {rb.method}): {name} {va['verdict']} (FDR {va['fdr']}, FAR {va['far']}) vs "
            f"{vb['verdict']} (FDR {vb['fdr']}, FAR {vb['far']})")


#: realisation-dependent designs found by this test ("seed-slot" → the measured violation); xfail(strict=True)
KNOWN: dict[str, str] = {}


def _design_cases():
    """(seed, slot): slot 0 the default design, slot k the k-th of :func:`_methods` (chosen when run, so that
    collecting the file loads no spec)."""
    out = []
    for seed in PLANTS:
        for slot in range(OTHER_METHODS + 1):
            cid = f"{seed}-{slot}"
            marks = [pytest.mark.xfail(strict=True, reason=KNOWN[cid])] if cid in KNOWN else []
            out.append(pytest.param(seed, slot, id=cid, marks=marks))
    return out


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "slot"), _design_cases())
def test_same_plant_written_another_way_gets_the_same_verdicts(seed, slot):
    """(a) per scenario the same verdict (up to the noise rule of :func:`_near_margin`), FAR within noise,
    R_u (R_d where claimed) of both exported generators ≈ 0; (c) in both results."""
    from fdi_cli.api import load_spec

    methods = _methods(load_spec(user_spec(seed)[0]), seed)
    if slot >= len(methods):
        pytest.skip(f"only {len(methods) - 1} other candidate methods apply")
    same_verdicts(seed, methods[slot])


#: designs whose verdicts depended on how the plant is written, found by this test on other seeds (seed, method; None:
#: the default design). Measured before the default observer weights and post-filters were made coordinate- and
#: unit-free (fdi_cli.design.observer_parity.fdf.default_filter_weights / residual_whitening,
#: fdi_cli.design.decoupling.uifdf_geometric.block_weights / output_whitening): fdf on 300 and 312 (V = I weighed
#: the outputs in their units: a process fault went from detected, FDR 0.975, to not detected, FDR 0.025), ui-freq
#: on 303 (x = T z alone: FDR 1.0 → 0.05, identity weights in the spec's state coordinates) and the default design
#: on 308 (fdf on one writing, parity on the other; sensor fault f2 detected, FDR 0.4, vs not, FDR 0.025).
WRITING_FIXED = [(300, "fdf"), (312, "fdf"), (303, "ui-freq"), (308, None)]


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "method"), [pytest.param(s, m, id=f"{s}-{m or 'default'}") for s, m in WRITING_FIXED])
def test_formerly_realisation_dependent_designs(seed, method):
    """The cases of :data:`WRITING_FIXED` give the same verdicts in both writings (the rule of :func:`same_verdicts`)."""
    same_verdicts(seed, method)


RTOL_SAME = 1e-10  #: ‖H_bᴴH_b − H_aᴴH_a‖ ≤ RTOL_SAME ‖H_aᴴH_a‖ for the stacked fault/disturbance responses H below


def _group_responses(spec: dict, gen: dict, pts, rows_apart: bool = False) -> list[np.ndarray]:
    """Per residual group, [R_d(p₁) R_f(p₁) … R_d(p_k) R_f(p_k)] of the exported generator composed here with the
    plant (R_· = G_r,y G_y,·; a sensor fault's column times its scenario magnitude, so that both writings describe
    the same physical fault; the plant ZOH-sampled for a discrete generator of a continuous plant), rows of the
    group only; ``rows_apart``: every residual row its own group (an identification filter's f̂_i is in the units
    of its fault)."""
    import fdi_cli as fdi

    plant = fdi.load_spec(spec).plant
    mag = {sc["fault"]: sc["magnitude"] for sc in spec["simulation"]["scenarios"]}
    w = np.ones(plant.kd + plant.Ef.shape[1])
    for f in plant.additive_faults:
        w[plant.kd + f.column] = mag[f.name] if f.kind == "sensor" else 1.0
    ng, ni, no = len(gen["A"]), len(gen["inputs"]), len(gen["outputs"])
    Ag, Bg = np.asarray(gen["A"], float).reshape(ng, ng), np.asarray(gen["B"], float).reshape(ng, ni)
    Cg, Dg = np.asarray(gen["C"], float).reshape(no, ng), np.asarray(gen["D"], float).reshape(no, ni)
    (A, E), F = _in_generator_domain(plant, np.hstack([plant.Ed, plant.Ef]), gen), np.hstack([plant.Fd, plant.Ff])
    H = np.hstack([(_tf(Ag, Bg, Cg, Dg, p)[:, plant.ku:] @ _tf(A, E, plant.C, F, p)) * w for p in pts])
    if rows_apart:
        return [H[[i]] for i in range(no)]
    groups = [g["rows"] for g in gen["groups"]] if gen.get("groups") else [list(range(no))]
    return [H[rows] for rows in groups]


#: (seed, method) whose default generator is composed in both writings (x = T z and y → S y together)
SAME_GENERATOR = [(300, "fdf"), (303, "fdf"), (308, "fdf"), (312, "fdf"), (300, "ui-freq"), (303, "ui-freq"),
                  (312, "ui-freq"), (303, "uifdf-geometric"), (312, "uifdf-geometric"), (308, "dos"), (312, "dos")]


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "method"), SAME_GENERATOR)
def test_default_generator_has_the_same_transfer_matrices_in_every_writing(seed, method):
    """Default gains and post-filters (no ``poles``/``L``/``V`` given): the exported generators of both writings,
    each composed here with its own plant, have the same fault and disturbance responses up to an orthogonal
    factor (the post-filter V → U V S⁻¹) and one positive factor per residual group (the residual scaling, a power
    of two): equal Gram matrices of the stacked responses at points on the stability boundary, relative
    tolerance :data:`RTOL_SAME` (measured: ≤ 7.3e-12 on these cases). Ding 2008, Sec. 7.2 (Kalman filter) and Sec. 7.10 (unified solution): a Riccati
    solution with Q → T⁻¹QT⁻ᵀ, R → S R S gives L → T⁻¹ L S⁻¹ and the same residual."""
    import fdi_cli as fdi

    spec, other, where = _writings(seed)
    ga, gb = fdi.export(spec, method=method), fdi.export(other, method=method)
    for k, err in enumerate(gram_differences(spec, other, ga, gb, seed)):
        assert err <= RTOL_SAME, f"{method} on {where}, group {k}: Gram matrices differ by {err:.2e} (relative)"


def gram_differences(spec: dict, other: dict, ga: dict, gb: dict, seed: int, rows_apart: bool = False) -> list[float]:
    """Per residual group (:func:`_group_responses`), ‖H_bᴴH_b − H_aᴴH_a‖ / ‖H_aᴴH_a‖ of the two writings' stacked
    fault/disturbance responses, H_b first scaled to ‖H_a‖ (one positive factor per group is free), at 8 seeded
    points on the stability boundary: 0 when both generators give the same residual up to an orthogonal factor."""
    rng = np.random.default_rng(seed)
    discrete = ga["domain"] != "continuous"
    pts = np.exp(1j * rng.uniform(0.01, math.pi, 8)) if discrete else 1j * 10 ** rng.uniform(-2, 2, 8)
    out = []
    for ha, hb in zip(_group_responses(spec, ga, pts, rows_apart), _group_responses(other, gb, pts, rows_apart),
                      strict=True):
        na, nb = np.linalg.norm(ha), np.linalg.norm(hb)
        if na == 0 or nb == 0:  # a row that sees nothing in one writing only differs entirely
            out.append(0.0 if na == nb else 1.0)
            continue
        hb = hb * (na / nb)
        Ga, Gb = ha.conj().T @ ha, hb.conj().T @ hb
        out.append(float(np.linalg.norm(Gb - Ga) / np.linalg.norm(Ga)))
    return out


@pytest.mark.slow
def test_outputs_in_other_units_are_not_refused():
    """Seed 20 (discrete, 2 outputs, S = diag(1e-3, 1e3)): unified refused the other writing because C X Cᵀ + F Fᵀ
    looked singular in the new units (λ_min/λ_max = 3.8e-15); fixed in numerics.factorization.inv_sqrt_psd."""
    import fdi_cli as fdi

    spec, _ = user_spec(20)
    a, b = fdi.export(spec, method="unified"), fdi.export(transformed(spec, 20)[0], method="unified")
    assert len(a["A"]) == len(b["A"])


@pytest.mark.slow
def test_parity_order_select_on_outputs_in_other_units_ends_in_an_fdi_error():
    """Seed 328 in other coordinates (n = 8, S = diag(1e-3, 1e3)): H̄_d H̄_dᵀ passes the rank test but is not
    numerically positive definite; the pencil's Cholesky factor raised a raw LinAlgError through the default
    design's candidates. Now a NumericsError (fixed in design.optimal.robust_parity.optimal_parity_vector)."""
    import fdi_cli as fdi
    from fdi_cli.errors import FdiError

    spec, _ = user_spec(328)
    with pytest.raises(FdiError):
        fdi.export(transformed(spec, 328)[0], method="parity-order-select")


@pytest.mark.slow
def test_a_far_warning_and_the_verdicts_agree():
    """(c) a result that warns that no scenario can be called detected calls none detected. Seed 331 in other units,
    default design: FAR 0.675 at a rounding-level threshold; s_f1 had FDR 1.0, "detected" by the Fisher test
    alone, under the warning (fixed: the verdict needs FAR < FAR_SEPARATION_LEVEL too)."""
    spec, _ = user_spec(331)
    res = _outcome(transformed(spec, 331)[0], None)
    if any("no scenario can be called detected" in w for w in res.json["warnings"]):
        assert all(v["verdict"] != "detected" for v in res.verdicts.values()), res.verdicts


@pytest.mark.slow
@pytest.mark.parametrize("seed", CLEAN)
def test_every_method_ends_in_a_result_or_an_fdi_error(seed):
    """(b) every applicable method (below the full budget: not the expensive ones nor LMI_OR_LONG) through the
    Python API, design only, on the plant and on its other writing: a result or an FdiError, nothing else; the
    first method that designs is also assessed and keeps (c)."""
    import fdi_cli as fdi
    from fdi_cli.design.registry import applicable_methods
    from fdi_cli.errors import FdiError

    spec, info = user_spec(seed)
    for s in (spec, transformed(spec, seed)[0]):
        assessed = False
        for m in applicable_methods(fdi.load_spec(s).plant):
            if SLOW < 1 and (m.cost == "expensive" or m.name in LMI_OR_LONG):
                continue
            try:
                res = fdi.design(s, method=m.name, runs=RUNS, simulate=not assessed)
            except FdiError:
                continue
            if not assessed:
                _own_promises(res, f"{m.name} on {info}")
                assessed = True


@pytest.mark.slow
@pytest.mark.parametrize("seed", CLEAN)
def test_cli_ends_with_a_documented_exit_code(seed, tmp_path):
    """(b) through the CLI: ``check`` and ``export`` of the plant and of its other writing, ``design`` (the
    default design) of the plant, exit 0–3 without a traceback; ``--json`` output parses, and (c) holds in the
    design's result."""
    import json

    from click.testing import CliRunner
    from conftest import dump_spec

    from fdi_cli.cli import main

    spec, info = user_spec(seed)
    spec["report"] = {"formats": ["json"]}  # the plots are not under test here
    for i, s in enumerate((spec, transformed(spec, seed)[0])):
        path = dump_spec(s, tmp_path / f"spec{i}.yaml")
        design = [["design", path, "--json", "--runs", "20", "--out", str(tmp_path / "out")]] if i == 0 else []
        for args in [["check", path, "--json"], ["export", path, "--json"], *design]:
            res = CliRunner().invoke(main, args)
            text = res.output + (res.stderr if res.stderr_bytes is not None else "")
            assert res.exit_code in (0, 1, 2, 3), f"{args[0]} on {info}: exit {res.exit_code}: {text[-2000:]}"
            assert "Traceback" not in text and not isinstance(res.exception, AssertionError), f"{args[0]}: {text[-2000:]}"
            if res.exit_code in (0, 1):
                doc = json.loads(res.stdout)
                if args[0] == "design":
                    for name, v in doc["assessment"]["verdict"].items():
                        assert v["verdict"] != "detected" or v["fdr"] > doc["assessment"]["far"], (name, v)


# ---- every method, one rewrite at a time --------------------------------------------------------------------

#: the rewrites of :func:`test_every_method_has_the_same_residual_in_every_writing`: x = T z with a random similarity
#: (cond T ≤ 20), x = T z with a badly conditioned diagonal scaling (1e-3 … 1e3, cond T = 1e6), outputs in other units
REWRITES = {"similarity": {"states": True, "outputs": False}, "diagonal": {"states": "diagonal", "outputs": False},
            "units": {"states": False, "outputs": True}}
#: relative tolerance of :func:`gram_differences` per rewrite (measured on SURVEY_SEEDS: ≤ 2.8e-9 for a similarity,
#: ≤ 8.3e-10 for output units, ≤ 1.1e-7 for the diagonal scaling, whose cond T = 1e6 the Riccati solutions pass on)
RTOL_REWRITE = {"similarity": 1e-8, "units": 1e-8, "diagonal": 1e-6}
#: user plants of the survey: continuous and discrete, k_d = 0 … 2, m = 1 … 4, with and without declared noise; between
#: them every method below LMI_OR_LONG and the expensive ones applies to at least one
SURVEY_SEEDS = [300, 301, 303, 306, 307, 308, 310, 312, 324]
#: families whose residual rows are compared one by one: an identification filter's f̂_i is in the units of its fault
#: (a sensor fault's estimate follows y → S y), an isolation filter's r_i = μ_i f_i likewise
ROWS_APART_FAMILIES = frozenset({"identification"})
ROWS_APART = frozenset({"isolation-filter"})
#: default designs whose residual still depends on how the plant is written (measured on SURVEY_SEEDS; where the cause
#: is known, the method's ``fdi methods NAME`` entry, "plant writing", says it): method → {rewrite: (seed, measured Gram
#: difference)} of the case that shows it most. Before the defaults were made coordinate- and unit-free, the list also
#: held uio (0.64 similarity), uido/uido-minorder (0.026 diagonal), ui-parity (1.0 diagonal), parity (0.92 units),
#: isolation-filter and fid-two-step (1.0), fid-pfi/-derivative/-uio (1.0 units), h2h2 (0.69 diagonal),
#: dos-modified and gos (1.0 units), fdf, dos, fault-subsets and hinf-to-hminus-lmi (0.02 units on the one-output seed
#: 310: the sensor fault's unit column in the default R)
WRITING_DEPENDENT: dict[str, dict[str, tuple[int, float]]] = {
    "do": {"similarity": (307, 0.043)},  # the parity vector of seed 307 (m = 2, discrete): cause not analysed
    "fid-lcf": {"units": (307, 0.18)},  # V N̂_f co-inner in the faults' units (Thm 14.2); sensor faults follow y
    "fid-optimal": {"similarity": (308, 1.3)},
    "h2-to-h2": {"units": (324, 0.36)},
    "h2-to-hminus": {"units": (310, 0.0091)},  # V = I in the LMIs of (7.257)
    "hinf-fi": {"similarity": (301, 0.78)},
    "hinf-to-hminus": {"units": (308, 1.4)},  # V̄ N̂_f co-inner in the faults' units (Thm 7.14)
    "integrated": {"units": (300, 0.95)},
    "isolation-freq": {"units": (300, 1.4)},
    "kalman": {"units": (308, 1.3)},  # the innovation in output units (Sec. 7.2); each row the same
    "parity-order-select": {"units": (310, 6.1e-06)},
    "ud-approx-matrix": {"similarity": (324, 0.62)},  # an SVD in the given coordinates (Sec. 7.3.1)
    "uido-gefang": {"similarity": (303, 0.046)},  # Alg. 6.9 on the balanced, row-normalised data
    "uifdf-eigen": {"similarity": (300, 1.3)},  # seeded free parameter vectors in the given coordinates (Alg. 6.5)
    "unified-general": {"units": (324, 1.1)},
}


def _survey_methods(spec: dict) -> list:
    """The methods of the survey that apply to the spec's plant (below the full budget not the expensive ones nor
    LMI_OR_LONG)."""
    import fdi_cli as fdi
    from fdi_cli.design.registry import applicable_methods

    return [m for m in applicable_methods(fdi.load_spec(spec).plant)
            if SLOW >= 1 or (m.cost != "expensive" and m.name not in LMI_OR_LONG)]


def _rewrite_differences(seed: int, rewrite: str, methods) -> dict:
    """method name → the largest Gram difference of its exported generators in both writings (rows apart for
    :data:`ROWS_APART`), or the FdiError class name of the writing that ends in one (None when both do)."""
    import fdi_cli as fdi
    from fdi_cli.errors import FdiError

    spec, _ = user_spec(seed)
    other = transformed(spec, seed, **REWRITES[rewrite])[0]
    out = {}
    for m in methods:
        gens = []
        for s in (spec, other):
            try:
                gens.append(fdi.export(s, method=m.name))
            except FdiError as exc:
                gens.append(type(exc).__name__)
        if all(isinstance(g, str) for g in gens):
            out[m.name] = None
        elif any(isinstance(g, str) for g in gens):
            out[m.name] = next(g for g in gens if isinstance(g, str))
        else:
            apart = m.family in ROWS_APART_FAMILIES or m.name in ROWS_APART
            out[m.name] = max(gram_differences(spec, other, *gens, seed, rows_apart=apart), default=0.0)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("rewrite", list(REWRITES))
@pytest.mark.parametrize("seed", SURVEY_SEEDS)
def test_every_method_has_the_same_residual_in_every_writing(seed, rewrite):
    """Every applicable method's default generator (no options) in both writings of one rewrite (:data:`REWRITES`),
    each composed here with its own plant: the same fault and disturbance responses up to an orthogonal factor and a
    positive factor per residual group (:func:`gram_differences` ≤ :data:`RTOL_REWRITE`), except the methods of
    :data:`WRITING_DEPENDENT`. A design that refuses one writing only must do so with a NumericsError (a solver's
    honest failure at rounding level), never with a structural refusal."""
    diffs = _rewrite_differences(seed, rewrite, _survey_methods(user_spec(seed)[0]))
    bad = {m: d for m, d in diffs.items() if m not in WRITING_DEPENDENT
           and (d not in (None, "NumericsError") and (isinstance(d, str) or d > RTOL_REWRITE[rewrite]))}
    assert not bad, f"seed {seed}, {rewrite}: the residual depends on the writing: {bad}"


@pytest.mark.slow
@pytest.mark.parametrize("method", sorted(WRITING_DEPENDENT))
def test_writing_dependent_methods_are_so(method):
    """Each method of :data:`WRITING_DEPENDENT` does differ on its recorded case (so that the list stays true: a
    method made coordinate-free must leave it)."""
    from fdi_cli.design.registry import get_method

    m = get_method(method)
    for rewrite, (seed, measured) in WRITING_DEPENDENT[method].items():
        d = _rewrite_differences(seed, rewrite, [m])[method]
        assert isinstance(d, float) and d > 10 * RTOL_REWRITE[rewrite], (method, rewrite, seed, d, measured)
