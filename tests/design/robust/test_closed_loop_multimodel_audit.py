"""Independent audit of the Ch. 8 designs on closed-loop model sets (Ding 2008, Sec. 3.6 with Ch. 8), on seeds the
other tests do not use.

Per seed: a random open-loop-unstable plant, a stabilising static or dynamic output feedback (declared under the
spec key ``controller``) and perturbed models A + E Δ_i G, C + F Δ_i G, every second one given in random state
coordinates. The same models are declared through the public API (a spec dict, ``fdi_cli.export``) as a
``multimodel`` set (every Ch. 8 method refuses it by name), as a polytope (the models are its vertices) and as a
norm-bounded Δ that contains every Δ_i (discrete seeds: also stochastic). For every design the exported generator
is composed here, from its raw arrays, with every model's closed loop in the model's own coordinates and with
sampled plants of the declared set; the d → r H∞ norm is computed by our own Hamiltonian iteration (Boyd–
Balakrishnan–Bruinsma–Steinbuch; discrete time through the norm-preserving Cayley map) and must be ≤ the exported
certificate γ (1 + 1e-6), all compositions stable. A design may refuse by name (exit 3 errors) instead.

CPU times are printed; a ≤ 10 s assert is made on the refusals only (a timed assert on a design would fail on a
loaded machine; the design times are measured in the audit table of the issue). The designs are slow (5–30 s of
CPU each at n = 6–8, refmodel-polytopic minutes): marked slow, the sampled plants scaled by FDI_SLOW_BUDGET,
refmodel-polytopic at the full budget only.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from budget import SLOW, scaled
from scipy.linalg import block_diag, expm, solve_continuous_are, solve_discrete_are

import fdi_cli
from fdi_cli.errors import MethodNotApplicable, NumericsError

#: (seed, discrete, dynamic controller, n, models): one discrete loop with an observer-based controller, one
#: continuous loop with a static gain
SEEDS = [(1007, True, True, 6, 5), (1008, False, False, 8, 6)]
#: refmodel-polytopic with its default vertex-dependent rounds ran past 95 s of CPU (and 11 min of wall time,
#: its 60 s time_limit notwithstanding) on the n = 6 discrete loop of seed 1007 on a loaded machine: the test
#: checks the certificate of its common-P design (the book's Alg. 8.2), which the time cap does not cut
OPTIONS = {"refmodel-polytopic": {"lyapunov": "common"}}
KIND_OF = {"uncertainty-as-disturbance": "norm_bounded", "refmodel-normbounded": "norm_bounded",
           "refmodel-polytopic": "polytopic", "hminus-hinf-polytopic": "polytopic",
           "stochastic-refmodel": "stochastic", "stochastic-refmodel-alt": "stochastic"}


def _ch8() -> list[str]:
    from fdi_cli.design.registry import all_methods

    return [m.name for m in all_methods() if m.chapter == 8]


def _stable_matrix(rng, n, discrete):
    blocks, k = [], 0
    while k < n:
        k += 1
        if n - k >= 1 and rng.random() < 0.4:
            k += 1
            re, im = -rng.uniform(0.3, 3.0), rng.uniform(0.3, 3.0)
            blocks.append(np.array([[re, im], [-im, re]]))
        else:
            blocks.append(np.array([[-rng.uniform(0.3, 3.0)]]))
    T = rng.standard_normal((n, n)) + 2 * np.eye(n)
    A = T @ block_diag(*blocks) @ np.linalg.inv(T)
    return expm(0.1 * A) if discrete else A


def _abscissa(A, discrete):
    e = np.linalg.eigvals(A)
    return float(np.max(np.abs(e))) if discrete else float(np.max(e.real))


def _stable(A, discrete):
    return _abscissa(A, discrete) < (1 - 1e-9 if discrete else -1e-9)


def closed_loop(mo, ctrl):
    """Plant (D = 0) with u = C_c x_c + D_c y + w, x_c' = A_c x_c + B_c y: from [w; d] to [u; y]."""
    A, B, C, Ed, Fd = (mo[k] for k in ("A", "B", "C", "Ed", "Fd"))
    Ac, Bc, Cc, Dc = (ctrl[k] for k in ("A", "B", "C", "D"))
    nc, ku, m = Ac.shape[0], B.shape[1], C.shape[0]
    Acl = np.block([[A + B @ Dc @ C, B @ Cc], [Bc @ C, Ac]])
    Bcl = np.block([[B, Ed + B @ Dc @ Fd], [np.zeros((nc, ku)), Bc @ Fd]])
    Ccl = np.block([[Dc @ C, Cc], [C, np.zeros((m, nc))]])
    Dcl = np.block([[np.eye(ku), Dc @ Fd], [np.zeros((m, ku)), Fd]])
    return Acl, Bcl, Ccl, Dcl


def compose(mo, ctrl, gen):
    """The exported generator [u; y] → r in series with the model's loop: [w; d] → r."""
    Al, Bl, Cl, Dl = closed_loop(mo, ctrl)
    Ag, Bg, Cg, Dg = gen
    A = np.block([[Al, np.zeros((Al.shape[0], Ag.shape[0]))], [Bg @ Cl, Ag]])
    return A, np.vstack([Bl, Bg @ Dl]), np.hstack([Dg @ Cl, Cg]), Dg @ Dl


def _sigma(A, B, C, D, s):
    return np.linalg.svd(C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D, compute_uv=False)[0]


def hinf(A, B, C, D, discrete, rtol=1e-9):
    """‖G‖∞ of a stable system: a frequency sweep, then the BBBS Hamiltonian iteration to relative ``rtol``."""
    if discrete:  # Cayley map z = (1 + s)/(1 − s): same H∞ norm
        n = A.shape[0]
        M = np.linalg.inv(A + np.eye(n))
        A, B, C, D = M @ (A - np.eye(n)), np.sqrt(2) * M @ B, np.sqrt(2) * C @ M, D - C @ M @ B
    ev = np.linalg.eigvals(A)
    grid = np.concatenate([[0.0], np.logspace(-5, 2, 300) * max(1.0, np.abs(ev).max()), np.abs(ev.imag)])
    lb = max([np.linalg.svd(D, compute_uv=False)[0]] + [_sigma(A, B, C, D, 1j * w) for w in grid])
    for _ in range(60):
        g = lb * (1 + 2 * rtol)
        Ri = np.linalg.inv(g * g * np.eye(D.shape[1]) - D.T @ D)
        A1 = A + B @ Ri @ D.T @ C
        H = np.block([[A1, B @ Ri @ B.T], [-C.T @ (np.eye(D.shape[0]) + D @ Ri @ D.T) @ C, -A1.T]])
        lam = np.linalg.eigvals(H)
        om = np.sort(lam.imag[(np.abs(lam.real) < 1e-7 * max(1.0, np.abs(lam).max())) & (lam.imag >= 0)])
        if om.size == 0:
            return lb
        cand = np.concatenate([om, (om[:-1] + om[1:]) / 2])
        new = max(_sigma(A, B, C, D, 1j * w) for w in cand)
        if new <= lb * (1 + rtol):
            return lb
        lb = new
    return lb


def _controller(rng, A, B, C, discrete, dynamic):
    ku, m, n = B.shape[1], C.shape[0], A.shape[0]
    if not dynamic:
        return None
    if discrete:
        X, Y = solve_discrete_are(A, B, np.eye(n), np.eye(ku)), solve_discrete_are(A.T, C.T, np.eye(n), np.eye(m))
        Kx = np.linalg.solve(np.eye(ku) + B.T @ X @ B, B.T @ X @ A)
        Lo = A @ Y @ C.T @ np.linalg.inv(np.eye(m) + C @ Y @ C.T)
    else:
        X, Y = solve_continuous_are(A, B, np.eye(n), np.eye(ku)), solve_continuous_are(A.T, C.T, np.eye(n), np.eye(m))
        Kx, Lo = B.T @ X, Y @ C.T
    return {"A": A - B @ Kx - Lo @ C, "B": Lo, "C": -Kx, "D": np.zeros((ku, m))}


def make_case(seed, discrete, dynamic, n, count):
    """The seeded loop and its models (module docstring); the perturbation bound is half the small-gain limit of
    the nominal closed loop, so that every plant of the ball (and of the polytope inside it) is stable in the loop."""
    rng = np.random.default_rng(seed)
    m, ku, kd, q = 3, 2, 3, 2
    B = rng.standard_normal((n, ku)) * (0.1 if discrete else 1.0)
    C = rng.standard_normal((m, n))
    for _ in range(200):
        if dynamic:
            A = _stable_matrix(rng, n, False)
            A = A + (rng.uniform(0.2, 0.8) - np.linalg.eigvals(A).real.max()) * np.eye(n)
            A = expm(0.1 * A) if discrete else A
            ctrl = _controller(rng, A, B, C, discrete, True)
        else:
            K = rng.standard_normal((ku, m))
            K *= (0.5 if discrete else 2.0) / np.linalg.norm(B @ K @ C, 2)
            A = _stable_matrix(rng, n, discrete) - B @ K @ C
            ctrl = {"A": np.zeros((0, 0)), "B": np.zeros((0, m)), "C": np.zeros((ku, 0)), "D": K}
        if _abscissa(A, discrete) > (1.02 if discrete else 0.05):
            break
    Ff = np.zeros((m, 2))
    Ff[0, 0] = 1.0
    Ef = np.column_stack([np.zeros(n), B[:, 0]]) if discrete else np.zeros((n, 2))
    if not discrete:
        Ff[1, 1] = 1.0
    nom = {"A": A, "B": B, "C": C, "D": np.zeros((m, ku)), "Ed": rng.standard_normal((n, kd)) * (0.1 if discrete else 1.0),
           "Fd": rng.standard_normal((m, kd)), "Ef": Ef, "Ff": Ff}
    E, F, G = rng.standard_normal((n, q)), 0.3 * rng.standard_normal((m, q)), rng.standard_normal((q, n))
    Al, Bl, Cl, _ = closed_loop({**nom, "Ed": E, "Fd": F}, ctrl)
    bound = 0.5 / hinf(Al, Bl[:, ku:], np.hstack([G, np.zeros((q, Al.shape[0] - n))]), np.zeros((q, q)), discrete)
    deltas = []
    for _ in range(count):
        D = rng.standard_normal((q, q))
        deltas.append(D / np.linalg.norm(D, 2) * bound * rng.uniform(0.6, 1.0))
    models = [{**nom, "A": A + E @ D @ G, "C": C + F @ D @ G} for D in deltas]
    own = []
    for i, mo in enumerate(models):
        if i % 2:
            T = rng.standard_normal((n, n)) + 3 * np.eye(n)
            Ti = np.linalg.inv(T)
            mo = {**mo, "A": Ti @ mo["A"] @ T, "B": Ti @ mo["B"], "C": mo["C"] @ T, "Ed": Ti @ mo["Ed"], "Ef": Ti @ mo["Ef"]}
        own.append(mo)
    return {"discrete": discrete, "nom": nom, "ctrl": ctrl, "E": E, "F": F, "G": G, "bound": float(bound),
            "deltas": deltas, "models": models, "own": own}


def _l(M):
    return np.asarray(M, float).tolist()


def spec_dict(case, kind):
    nom, ctrl = case["nom"], case["ctrl"]
    m, ku = nom["C"].shape[0], nom["B"].shape[1]
    plant = {"domain": "discrete" if case["discrete"] else "continuous", "ts": 0.1,
             "inputs": [f"u{i + 1}" for i in range(ku)], "outputs": [f"y{i + 1}" for i in range(m)],
             "A": _l(nom["A"]), "B": _l(nom["B"]), "C": _l(nom["C"]), "D": _l(nom["D"])}
    dist = [{"name": f"d{j + 1}", "B": _l(nom["Ed"][:, [j]]), "D": _l(nom["Fd"][:, [j]]), "bound": {"l2": 1.0}}
            for j in range(nom["Ed"].shape[1])]
    second = ({"name": "f_u1", "kind": "actuator", "input": "u1"} if case["discrete"] else
              {"name": "f_y2", "kind": "sensor", "output": "y2"})
    c = {"D": _l(ctrl["D"]), "feedback": "positive"}
    if ctrl["A"].shape[0]:
        c.update({"A": _l(ctrl["A"]), "B": _l(ctrl["B"]), "C": _l(ctrl["C"])})
    E, F, G, b = case["E"], case["F"], case["G"], case["bound"]
    unc = {"multimodel": {"multimodel": {"models": [{k: _l(mo[k]) for k in ("A", "B", "C", "D", "Ed", "Fd", "Ef", "Ff")}
                                                    for mo in case["own"]]}},
           "polytopic": {"polytopic": {"vertices": [{"A": _l(mo["A"]), "C": _l(mo["C"])} for mo in case["models"]]}},
           "norm_bounded": {"norm_bounded": {"E": _l(E), "F": _l(F), "G": _l(G), "bound": b}},
           "stochastic": {"stochastic": {"terms": [{"A": _l(b * np.outer(E[:, j], G[j])),
                                                    "C": _l(b * np.outer(F[:, j], G[j])), "std": 0.5}
                                                   for j in range(E.shape[1])]}}}[kind]
    return {"fdi": 1, "name": f"audit_{kind}", "plant": plant, "disturbances": dist, "controller": c,
            "faults": [{"name": "f_y1", "kind": "sensor", "output": "y1"}, second], "uncertainty": unc}


def _generator(doc):
    ng, ni, no = len(doc["A"]), len(doc["inputs"]), len(doc["outputs"])
    return tuple(np.asarray(doc[k], float).reshape(shape) for k, shape in
                 (("A", (ng, ng)), ("B", (ng, ni)), ("C", (no, ng)), ("D", (no, ni))))


def _sampled(case, kind, count, rng):
    nom, E, F, G, b = case["nom"], case["E"], case["F"], case["G"], case["bound"]
    out = []
    for _ in range(count):
        if kind == "polytopic":
            D = sum(w * d for w, d in zip(rng.dirichlet(np.ones(len(case["deltas"]))), case["deltas"]))
        else:
            D = rng.standard_normal((G.shape[0], G.shape[0]))
            D = D / np.linalg.norm(D, 2) * b * (1.0 if rng.random() < 0.5 else rng.uniform())
        out.append({**nom, "A": nom["A"] + E @ D @ G, "C": nom["C"] + F @ D @ G})
    return out


@pytest.fixture(scope="module", params=SEEDS, ids=[f"seed{s[0]}" for s in SEEDS])
def case(request):
    return make_case(*request.param)


def test_the_family_is_open_loop_unstable_in_stable_loops(case):
    d = case["discrete"]
    assert not _stable(case["nom"]["A"], d)
    assert all(_stable(closed_loop(mo, case["ctrl"])[0], d) for mo in case["own"])
    assert not np.allclose(case["own"][1]["A"], case["models"][1]["A"], atol=0.5)  # its own coordinates


@pytest.mark.parametrize("method", sorted(KIND_OF))
def test_every_ch8_method_refuses_the_model_set_by_name_in_seconds(case, method):
    assert method in _ch8()
    t = time.process_time()
    with pytest.raises(MethodNotApplicable, match="multimodel uncertainty: the models have no common state"):
        fdi_cli.export(spec_dict(case, "multimodel"), method=method)
    assert time.process_time() - t < 10


def test_every_ch8_method_is_audited():
    assert sorted(_ch8()) == sorted(KIND_OF)


def _options(method) -> dict | None:
    """:data:`OPTIONS`; below the full budget the γ search of hminus-hinf-polytopic gets the work budget
    :data:`REDUCED_SOLVES` (deterministic: the design ends with its best verified γ or a named refusal, both checked;
    measured on seed 1007: 25 s → 9.5 s)."""
    opts = dict(OPTIONS.get(method) or {})
    if SLOW < 1 and method in REDUCED_SOLVES:
        opts["solve_budget"] = REDUCED_SOLVES[method]
    return opts or None


#: work budgets (LMI solves) of the γ searches below the full budget
REDUCED_SOLVES = {"hminus-hinf-polytopic": 4}


@pytest.mark.slow
@pytest.mark.parametrize("method", sorted(KIND_OF))
def test_certificate_bounds_every_model_and_sampled_plants(case, method):
    """The design with default options (refmodel-polytopic: lyapunov common, :data:`OPTIONS`) on the declaration its
    method takes: a named refusal, or a certificate γ
    (``fdi export`` ``certificate.gamma_dr``) that bounds the d → r gain of the exported generator composed
    independently with every model in its own coordinates and 200 × FDI_SLOW_BUDGET sampled plants, all stable.
    A design without a certificate must say so (a warning on the design, gamma_dr null)."""
    kind = KIND_OF[method]
    if method == "refmodel-polytopic" and SLOW < 1:
        pytest.skip("refmodel-polytopic runs minutes of CPU on these loops (measured: > 95 s at n = 6 with its "
                    "default rounds, 66 s with a work budget of 1 solve and then no d → r certificate); full budget "
                    "only")
    if kind == "stochastic" and not case["discrete"]:
        pytest.skip("the stochastic designs are discrete-time")
    t = time.process_time()
    try:
        doc = fdi_cli.export(spec_dict(case, kind), method=method, options=_options(method))
    except (MethodNotApplicable, NumericsError) as exc:
        print(f"{method}: refused by name in {time.process_time() - t:.1f} s CPU: {exc}")
        assert len(str(exc)) > 40
        return
    print(f"{method}: designed in {time.process_time() - t:.1f} s CPU")
    gen = _generator(doc)
    disc, ku, kd = case["discrete"], case["nom"]["B"].shape[1], case["nom"]["Ed"].shape[1]
    assert _stable(gen[0], disc)
    cert = doc["certificate"]
    assert cert is not None and cert["loop"].startswith("closed")
    gamma = cert["gamma_dr"]
    plants = case["own"]
    if kind != "stochastic":
        plants = plants + _sampled(case, kind, scaled(200, 20), np.random.default_rng(5))
    worst = 0.0
    for i, mo in enumerate(plants):
        A, B, C, D = compose(mo, case["ctrl"], gen)
        assert _stable(A, disc), i
        worst = max(worst, hinf(A, B[:, ku:ku + kd], C, D[:, ku:ku + kd], disc))
    if kind == "stochastic":
        return  # a mean-square certificate of white parameters: no worst-case bound over constant models
    assert gamma is not None, "a worst-case design without its d → r certificate"
    assert worst <= gamma * (1 + 1e-6), f"{method}: composed {worst:.9g} > certified {gamma:.9g}"
