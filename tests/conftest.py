"""Shared fixtures: seeded random plants and spec files.

* :func:`random_plant` — a random :class:`fdi_cli.model.plant.Plant` with named channels, faults of
  every additive kind (sensor: F_f = e_i; actuator: E_f = B column, F_f = D column; process: random
  columns) and bounded disturbance groups. Generic random data make (C, A) observable and every
  fault's G_yf nonzero with probability one.
* :func:`plant_spec_dict` — the same plant as a spec dict (DESIGN §4) for the YAML loader.
* ``write_spec`` fixture — writes a spec dict to a YAML file in ``tmp_path`` and returns its path.
"""

from __future__ import annotations

import os
from dataclasses import replace

# as the CLI does (fdi_cli/cli.py): single-threaded BLAS for many small products
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import yaml  # noqa: E402

from fdi_cli.model.plant import DisturbanceGroup, Fault, Plant  # noqa: E402


def _random_A(rng, n, domain, stable, ts):
    """A = T J T^-1 with J real block-diagonal: real poles and complex pairs with Re λ in [-3, -0.2]
    (or one real unstable pole in [0.1, 1] if not ``stable``); discrete plants use e^{A ts}."""
    J = np.zeros((n, n))
    i = 0
    while i < n:
        re = -rng.uniform(0.2, 3.0)
        if n - i >= 2 and rng.random() < 0.5:
            im = rng.uniform(0.2, 3.0)
            J[i:i + 2, i:i + 2] = [[re, im], [-im, re]]
            i += 2
        else:
            J[i, i] = re
            i += 1
    if not stable:
        J[n - 1, n - 1] = rng.uniform(0.1, 1.0)
        if n >= 2 and J[n - 2, n - 1] != 0:  # the last block was a pair: make it two real poles
            J[n - 2, n - 1] = J[n - 1, n - 2] = 0.0
    T = rng.standard_normal((n, n)) + 2 * np.eye(n)
    A = T @ J @ np.linalg.inv(T)
    if domain == "discrete":
        from scipy.linalg import expm

        A = expm(A * ts)  # continuous spectrum mapped into (or, if unstable, out of) the unit disk
    return A


def random_plant(rng: np.random.Generator, n: int = 3, m: int = 2, ku: int = 1, kd: int = 1, kf: int = 2,
                 domain: str = "continuous", ts: float = 0.1, stable: bool = True, feedthrough: bool = False,
                 bound_kind: str = "l2", bound: float = 1.0, fault_kinds=None) -> Plant:
    """A seeded random plant.

    Faults cycle through ``fault_kinds`` (default sensor, actuator, process; kinds without a target
    channel are skipped). Disturbances: one group per column, each with ``bound_kind`` (l2 | peak |
    None) and ``bound``. ``feedthrough`` adds random D and F_d. ``ts`` is kept also for continuous
    plants (used to discretise and to simulate).
    """
    A = _random_A(rng, n, domain, stable, ts)
    B = rng.standard_normal((n, ku))
    C = rng.standard_normal((m, n))
    D = rng.standard_normal((m, ku)) if feedthrough else np.zeros((m, ku))
    Ed = rng.standard_normal((n, kd))
    Fd = rng.standard_normal((m, kd)) if feedthrough else np.zeros((m, kd))
    kinds = list(fault_kinds or ("sensor", "actuator", "process"))
    kinds = [k for k in kinds if not (k == "actuator" and ku == 0)]
    states = tuple(f"x{i + 1}" for i in range(n))
    inputs = tuple(f"u{i + 1}" for i in range(ku))
    outputs = tuple(f"y{i + 1}" for i in range(m))
    Ef, Ff, faults = np.zeros((n, kf)), np.zeros((m, kf)), []
    for j in range(kf):
        kind = kinds[j % len(kinds)]
        if kind == "sensor":
            i = j % m
            Ff[i, j] = 1.0
            faults.append(Fault(f"f{j + 1}", "sensor", j, target=outputs[i]))
        elif kind == "actuator":
            i = j % ku
            Ef[:, j], Ff[:, j] = B[:, i], D[:, i]
            faults.append(Fault(f"f{j + 1}", "actuator", j, target=inputs[i]))
        else:
            Ef[:, j] = rng.standard_normal(n)
            faults.append(Fault(f"f{j + 1}", "process", j))
    groups = tuple(DisturbanceGroup(f"d{i + 1}", (i,), bound_kind, bound if bound_kind else None)
                   for i in range(kd))
    return Plant(A=A, B=B, C=C, D=D, Ed=Ed, Fd=Fd, Ef=Ef, Ff=Ff, domain=domain, ts=ts, states=states,
                 inputs=inputs, outputs=outputs, disturbances=groups, faults=tuple(faults))


def random_polytopic_plant(seed: int, n: int = 3, nv: int = 2, m: int = 2, domain: str = "continuous",
                           size: float = 0.5):
    """Random plant with F_d of full row rank and ``nv`` vertices A + δ_i, B + β_i, C + κ_i, with
    ‖δ_i‖ ≤ size/(2‖P‖) for Aᵀ P + P A = −I (so P is a common Lyapunov matrix: quadratically stable)."""
    from scipy.linalg import solve_continuous_lyapunov, solve_discrete_lyapunov

    from fdi_cli.model.uncertainty import Polytopic

    rng = np.random.default_rng(seed)
    p = random_plant(rng, n=n, m=m, ku=1, kd=m, kf=2, feedthrough=True, domain=domain)
    if domain == "discrete":
        P = solve_discrete_lyapunov(p.A.T, np.eye(n))
        r = size / (2 * np.linalg.norm(P, 2) * (np.linalg.norm(p.A, 2) + 1))
    else:
        P = solve_continuous_lyapunov(p.A.T, -np.eye(n))
        r = size / (2 * np.linalg.norm(P, 2))
    verts = []
    for _ in range(nv):
        dA = rng.standard_normal((n, n))
        v = {k: np.array(getattr(p, k)) for k in ("A", "B", "C", "D", "Ed", "Fd")}
        v["A"] = p.A + r * dA / np.linalg.norm(dA, 2)
        v["B"] = p.B * (1 + 0.2 * rng.standard_normal(p.B.shape))
        v["C"] = p.C + 0.05 * np.abs(p.C).max() * rng.standard_normal(p.C.shape)
        verts.append(v)
    U = Polytopic(tuple(verts))
    return replace(p, meta={"uncertainty": U}), U


def plant_spec_dict(plant: Plant, name: str = "random", method: str | None = "fdf", **sections) -> dict:
    """The spec dict (DESIGN §4) that the loader turns back into ``plant`` (same channel order)."""
    def mat(M):
        return np.asarray(M, float).tolist()

    p = {"domain": plant.domain, "ts": plant.ts, "states": list(plant.states), "inputs": list(plant.inputs),
         "outputs": list(plant.outputs), "A": mat(plant.A), "C": mat(plant.C), "D": mat(plant.D)}
    if plant.ku:
        p["B"] = mat(plant.B)
    else:
        p.pop("D")
    dist = []
    for g in plant.disturbances:
        d = {"name": g.name, "B": mat(plant.Ed[:, list(g.cols)]), "D": mat(plant.Fd[:, list(g.cols)])}
        if g.bound_kind:
            d["bound"] = {g.bound_kind: float(g.bound)}
        dist.append(d)
    faults = []
    for f in plant.faults:
        if f.kind == "sensor":
            faults.append({"name": f.name, "kind": "sensor", "output": f.target})
        elif f.kind == "actuator":
            faults.append({"name": f.name, "kind": "actuator", "input": f.target})
        else:
            faults.append({"name": f.name, "kind": "process", "B": mat(plant.Ef[:, [f.column]]),
                           "D": mat(plant.Ff[:, [f.column]])})
    spec = {"fdi": 1, "name": name, "plant": p, "disturbances": dist, "faults": faults}
    if method:
        spec["design"] = {"method": method}
    spec.update(sections)
    return spec


def dump_spec(spec: dict, path) -> str:
    """Write ``spec`` as YAML (floats round-trip exactly through repr) and return the path."""
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(spec, fh, sort_keys=False)
    return str(path)


def small_spec(name: str, **sections) -> dict:
    """A 2-state continuous spec (one sensor fault f1, one l2-bounded disturbance, method fdf, 30 runs of
    10 s, a 100-unit step fault at 5 s in scenario s1) that designs in about a second; ``sections``
    replace top-level keys."""
    rng = np.random.default_rng(42)
    plant = random_plant(rng, 2, 1, 1, kd=1, kf=1, domain="continuous", ts=0.05, bound_kind="l2", bound=1.0,
                         fault_kinds=["sensor"])
    sim = {"duration": 10.0, "runs": 30, "seed": 3,
           "scenarios": [{"name": "s1", "fault": "f1", "shape": "step", "start": 5.0, "magnitude": 100.0}]}
    spec = plant_spec_dict(plant, name, "fdf", evaluation={"function": "rms", "window": 0.5},
                           simulation=sim)
    spec.update(sections)
    return spec


@pytest.fixture
def write_spec(tmp_path):
    """``write_spec(spec_dict_or_text, name="spec")`` → path of a YAML file in ``tmp_path``."""
    def _write(spec, name: str = "spec") -> str:
        path = tmp_path / f"{name}.yaml"
        if isinstance(spec, str):
            path.write_text(spec, encoding="utf-8")
            return str(path)
        return dump_spec(spec, path)

    return _write


@pytest.fixture
def rng():
    return np.random.default_rng(20080101)


def static_feedback(K: np.ndarray):
    """The spec's controller object (positive feedback form) of the static output feedback u = K y + w."""
    from fdi_cli.spec.build import Controller

    ku, m = K.shape
    return Controller(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((ku, 0)), np.asarray(K, float),
                      np.zeros((0, ku)), np.eye(ku), tuple(range(m)))


def random_closed_loop_plant(seed: int, n: int = 6, nv: int = 5, m: int = 3, domain: str = "continuous",
                             size: float = 0.3, ts: float = 0.1):
    """An open-loop unstable plant with a stabilising static output feedback u = K y + w (plant.meta["controller"])
    and ``nv`` polytope vertices A + δ_i, C + κ_i (affine in the closed loop: B is not uncertain), with
    ‖δ_i‖ ≤ size/(2‖P‖) for the closed-loop Lyapunov matrix P (a common Lyapunov matrix of the vertex loops).
    Returns (plant, polytope, K)."""
    from scipy.linalg import expm, solve_continuous_lyapunov, solve_discrete_lyapunov

    from fdi_cli.model.uncertainty import Polytopic

    rng = np.random.default_rng(seed)
    for _ in range(100):
        p = random_plant(rng, n=n, m=m, ku=2, kd=m, kf=2, feedthrough=True, domain="continuous", ts=ts)
        p = replace(p, D=np.zeros((m, 2)), Ff=np.where(np.abs(p.Ff) > 0, p.Ff, 0.0))
        K = rng.standard_normal((2, m))
        K *= 2.0 / np.linalg.norm(p.B @ K @ p.C, 2)
        Acl_target = p.A  # stable by construction: the open loop is A_cl − B K C
        A = Acl_target - p.B @ K @ p.C
        if np.max(np.linalg.eigvals(A).real) > 0.05:
            break
    p = replace(p, A=A)
    if domain == "discrete":
        Ad = expm(np.block([[A, p.B, p.Ed, p.Ef], [np.zeros((p.ku + p.kd + p.kf, n + p.ku + p.kd + p.kf))]]) * ts)
        cols = np.cumsum([n, p.ku, p.kd, p.kf])
        p = replace(p, A=Ad[:n, :n], B=Ad[:n, cols[0]:cols[1]], Ed=Ad[:n, cols[1]:cols[2]], Ef=Ad[:n, cols[2]:cols[3]],
                    domain="discrete")
        K = K * 0.5  # the sampled loop: re-checked below
        Acl = p.A + p.B @ K @ p.C
        if np.max(np.abs(np.linalg.eigvals(Acl))) >= 1:
            raise RuntimeError("the sampled static feedback does not stabilise")
        P = solve_discrete_lyapunov(Acl.T, np.eye(n))
        r = size / (2 * np.linalg.norm(P, 2) * (np.linalg.norm(Acl, 2) + 1))
    else:
        Acl = p.A + p.B @ K @ p.C
        P = solve_continuous_lyapunov(Acl.T, -np.eye(n))
        r = size / (2 * np.linalg.norm(P, 2))
    verts = []
    for _ in range(nv):
        dA = rng.standard_normal((n, n))
        v = {k: np.array(getattr(p, k)) for k in ("A", "B", "C", "D", "Ed", "Fd")}
        v["A"] = p.A + r * dA / (2 * np.linalg.norm(dA, 2))
        dC = rng.standard_normal(p.C.shape)
        v["C"] = p.C + r * dC / (2 * np.linalg.norm(dC, 2) * max(1.0, np.linalg.norm(p.B @ K, 2)))
        verts.append(v)
    U = Polytopic(tuple(verts))
    return replace(p, meta={"uncertainty": U, "controller": static_feedback(K)}), U, K


class _SharedExecutor:
    """A Dask executor shared by several tests: ``close()`` (which ``executor.use`` calls) leaves it running;
    the session closes it at the end."""

    def __init__(self, executor):
        self._executor = executor

    def __getattr__(self, name):
        return getattr(self._executor, name)

    def close(self) -> None:
        return None


#: the LocalClusters started by :func:`local_cluster`, by worker count (closed when the tests sharing them are done)
_CLUSTERS: dict = {}
#: the xdist group of the tests that use :func:`local_cluster`
CLUSTER_GROUP = "dask-local-cluster"


@pytest.fixture(scope="session")
def local_cluster():
    """``local_cluster(workers)`` → a :class:`fdi_cli.executor.DaskExecutor` on a LocalCluster of ``workers``
    processes, started on first use (a few seconds) and shared by the tests of the xdist group
    ``dask-local-cluster``, which ``make test`` runs on one worker, one after another; the clusters are closed after
    the group's last test (:func:`pytest_runtest_teardown`: an idle cluster costs about 3 s CPU a minute, measured,
    for the rest of the session otherwise)."""
    pytest.importorskip("dask.distributed")
    from fdi_cli.executor import DaskExecutor

    def get(workers: int):
        if workers not in _CLUSTERS:
            _CLUSTERS[workers] = DaskExecutor(workers=workers)
        return _SharedExecutor(_CLUSTERS[workers])

    yield get
    _close_clusters()


def _close_clusters() -> None:
    while _CLUSTERS:
        _CLUSTERS.popitem()[1].close()


def _in_cluster_group(item) -> bool:
    return any(m.args[:1] == (CLUSTER_GROUP,) for m in item.iter_markers("xdist_group"))


def pytest_runtest_teardown(item, nextitem):
    """Close the shared LocalClusters when the next test is not one of the group that shares them (started again if a
    later test asks: a run without xdist reaches the group's files apart)."""
    if _CLUSTERS and (nextitem is None or not _in_cluster_group(nextitem)):
        _close_clusters()
