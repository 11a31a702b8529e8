"""The contract every registered design method keeps (``fdi methods``), checked independently.

Each method of the registry (:func:`fdi_cli.design.registry.all_methods`) has cases on seeded random plants
whose generator (plant family) fits what the method needs — unknown inputs or none, faults of some kinds,
measurement noise, model uncertainty:

* **designs**: the generator that ``fdi export --json`` writes (:func:`fdi_cli.api.exported` of the design)
  is composed here, with numpy only, with the plant (ZOH-sampled by ``scipy.linalg.expm`` when the generator
  is discrete and the plant continuous), at frequency points:

  - R_u = G_r,u + G_r,y G_yu ≈ 0: ‖R_u(p)‖₂ ≤ ``RTOL_U`` ‖G_r,y(p)‖₂ ‖G_yu(p)‖₂ at every test point;
  - the generator is stable (eigenvalues of its A computed here: Re λ < 0, or |λ| < 1);
  - the indices it claims match a recomputation: the achieved indices of result.json (‖R_d‖∞, ‖R_d‖₂,
    ‖R_f‖∞ per fault, H− of R_f) and the method's own claims (``checks["claimed_…"]``, robust certificates
    ``certified_gamma_dr`` ≥ the nominal ‖R_d‖∞) — H∞ and H− by a dense frequency sweep with a local
    refinement, H2 by a Lyapunov equation of the composed system (scipy), relative tolerance ``RTOL_INDEX``;

* **refuses**: the design raises :class:`~fdi_cli.errors.MethodNotApplicable` (exit code 3) whose condition
  names what failed (it matches the case's pattern); one refusal is also run through ``fdi export`` (exit 3,
  the condition on stderr).

Every registered method has at least one case (``test_every_method_has_a_case``). Robust (Ch. 8) and LMI
trade-off designs are ``slow``. A case that violates the contract is a bug: it is listed in ``KNOWN`` as
``xfail(strict=True)`` with the measured violation.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace

import numpy as np
import pytest
from budget import SLOW as BUDGET
from conftest import plant_spec_dict, random_plant, random_polytopic_plant
from scipy.linalg import expm, solve_continuous_lyapunov, solve_discrete_lyapunov
from scipy.optimize import minimize_scalar

from fdi_cli.api import exported, load_spec
from fdi_cli.design.registry import all_methods
from fdi_cli.errors import EXIT_NUMERICS, MethodNotApplicable
from fdi_cli.pipeline import design_one

RTOL_U = 1e-8  #: ‖R_u‖ relative to ‖G_r,y‖‖G_yu‖ (10× the package's known_input_rtol: test points differ)
RTOL_INDEX = 2e-3  #: claimed or reported index against the independent recomputation
GRID = 1000  #: sweep points (log and, discrete, also linear; plus 0, ∞ and refinements of the best extrema)


# ---- plant families ------------------------------------------------------------------------------

def basic(seed, domain):
    """n = 3, m = 2, one input, one disturbance (k_d < m: perfect decoupling solvable), a sensor and an actuator fault."""
    return random_plant(np.random.default_rng(seed), n=3, m=2, ku=1, kd=1, kf=2, domain=domain), {}


def wide(seed, domain):
    """k_d = m = 2 with feedthrough (F_d full row rank): no perfect decoupling, the Ch. 7 trade-offs apply."""
    return random_plant(np.random.default_rng(seed), n=3, m=2, ku=1, kd=2, kf=2, domain=domain, feedthrough=True), {}


def noisy(seed, domain):
    """No disturbance, process and measurement noise (Kalman filter)."""
    rng = np.random.default_rng(seed)
    p = random_plant(rng, n=3, m=2, ku=1, kd=0, kf=2, domain=domain)
    return p, {"noise": {"process": {"B": rng.standard_normal((3, 2)).tolist(), "covariance": np.eye(2).tolist()},
                         "measurement": {"covariance": (0.1 * np.eye(2)).tolist()}}}


def tall(seed, domain):
    """m = 3 outputs, two faults (sensor, actuator), no disturbance: isolation and identification."""
    return random_plant(np.random.default_rng(seed), n=3, m=3, ku=1, kd=0, kf=2, domain=domain), {}


def sensors(seed, domain):
    """m = 3 outputs, a sensor fault on each (isolated fault channels)."""
    return random_plant(np.random.default_rng(seed), n=3, m=3, ku=1, kd=0, kf=3, domain=domain,
                        fault_kinds=("sensor",)), {}


def process(seed, domain):
    """k_f = m = 2 process faults with F_f = 0 (the geometric isolation model y = C x)."""
    return random_plant(np.random.default_rng(seed), n=3, m=2, ku=1, kd=0, kf=2, domain=domain,
                        fault_kinds=("process",)), {}


def norm_bounded(seed, domain):
    """``basic`` with a small norm-bounded uncertainty E Δ G, σ_max(Δ) ≤ 1."""
    rng = np.random.default_rng(seed)
    p = random_plant(rng, n=3, m=2, ku=1, kd=1, kf=2, domain=domain)
    return p, {"uncertainty": {"norm_bounded": {"E": (0.1 * rng.standard_normal((3, 1))).tolist(),
                                                "G": (0.1 * rng.standard_normal((1, 3))).tolist(), "bound": 1.0}}}


def polytopic(seed, domain):
    """``wide``-like plant with two quadratically stable vertices of A, B, C."""
    p, U = random_polytopic_plant(seed, n=3, nv=2, m=2, domain=domain)
    verts = [{k: np.asarray(v[k]).tolist() for k in ("A", "B", "C")} for v in U.vertices]
    return replace(p, meta={}), {"uncertainty": {"polytopic": {"vertices": verts}}}


def stochastic(seed, domain):
    """Discrete ``basic`` with A + p A_1, p zero-mean white of variance 1, small A_1 (mean-square stable)."""
    rng = np.random.default_rng(seed)
    p = random_plant(rng, n=3, m=2, ku=1, kd=1, kf=2, domain="discrete")
    return p, {"uncertainty": {"stochastic": {"terms": [{"A": (0.05 * rng.standard_normal((3, 3))).tolist(),
                                                        "variance": 1.0}]}}}


# ---- the cases -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Case:
    method: str
    expect: str  # designs | refuses
    plant: object  # a plant family above
    domain: str = "continuous"
    options: dict = field(default_factory=dict)
    match: str = ""  # refuses: a pattern the condition must contain
    slow: bool = False
    seeds: tuple[int, ...] | None = None  # instead of the budget's seeds (a plant family that applies only for some)

    @property
    def id(self) -> str:
        seeds = "" if self.seeds is None else "-s" + "-".join(map(str, self.seeds))
        return f"{self.method}-{self.expect}-{self.plant.__name__}-{self.domain[0]}t{seeds}"


CT, DT = "continuous", "discrete"
PUIDP = r"perfect decoupling does not exist|rank\[A−pI"
NO_D = r"no unknown input|no unknown inputs d"
SOLVABLE = r"decoupling is solvable|no approximation is needed"
CT_ONLY = r"continuous-time plants only"
NO_UNC = r"no model uncertainty is declared"
GEFANG = {"G": np.diag([-1.0, -2.0, -3.0]).tolist(), "X": [[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]}
GEFANG_DT = {"G": np.diag([0.1, 0.2, 0.3]).tolist(), "X": GEFANG["X"]}


def _cases() -> list[Case]:
    out = []

    def both(method, plant, **kw):
        out.extend([Case(method, "designs", plant, CT, **kw), Case(method, "designs", plant, DT, **kw)])

    def refuses(method, plant, match, domain=CT, **kw):
        out.append(Case(method, "refuses", plant, domain, match=match, **kw))

    # Ch. 5: fault detection filter, diagnostic observers, parity space
    for m in ("fdf", "do", "parity"):
        both(m, basic)
    out += [Case("do-gefang", "designs", basic, CT, GEFANG), Case("do-gefang", "designs", basic, DT, GEFANG_DT)]
    # Ch. 6: perfect unknown-input decoupling
    for m in ("ui-freq", "uifdf-eigen", "uifdf-geometric", "uido-gefang", "uido", "ui-parity", "uido-minorder"):
        both(m, basic)
        refuses(m, wide, PUIDP)
        refuses(m, tall, NO_D, DT)
    both("uio", basic)
    refuses("uio", wide, r"F_d ≠ 0")
    # Ch. 7: optimal and approximate decoupling
    both("kalman", noisy)
    refuses("kalman", basic, r"measurement-noise covariance")
    for m in ("ud-approx-matrix", "ud-approx-parity", "parity-opt", "parity-order-select", "h2h2", "h2-observer",
              "unified"):
        both(m, wide)
        refuses(m, basic, SOLVABLE + r"|Ḡ_dḠ_d\* is singular")
    both("h2-to-h2", wide, slow=True)
    refuses("h2-to-h2", basic, SOLVABLE)
    out.append(Case("hinf-fi", "designs", basic, CT))
    refuses("hinf-fi", basic, CT_ONLY, DT)
    for m in ("h2-to-hminus", "hinf-to-hminus-lmi"):
        out.append(Case(m, "designs", wide, CT, slow=True))
        refuses(m, wide, CT_ONLY, DT)
        refuses(m, basic, r"F_f lacks full column rank")
    both("hinf-to-hminus", wide)
    refuses("hinf-to-hminus", basic, r"F_f lacks full row rank")
    both("unified-general", basic)
    # Ch. 8: model uncertainty
    out.append(Case("uncertainty-as-disturbance", "designs", norm_bounded, DT, slow=True))
    refuses("uncertainty-as-disturbance", polytopic, r"needs norm_bounded")
    both("refmodel-normbounded", norm_bounded, slow=True)
    refuses("refmodel-normbounded", basic, NO_UNC)
    out.append(Case("refmodel-polytopic", "designs", polytopic, DT, slow=True))
    refuses("refmodel-polytopic", norm_bounded, r"needs polytopic")
    out.append(Case("hminus-hinf-polytopic", "designs", polytopic, CT, {"gamma": 10.0}, slow=True))
    refuses("hminus-hinf-polytopic", basic, NO_UNC + r"|polytopic", options={"gamma": 10.0})
    for m in ("stochastic-refmodel", "stochastic-refmodel-alt"):
        out.append(Case(m, "designs", stochastic, DT, slow=True))
        refuses(m, polytopic, r"needs stochastic")
    # Ch. 12: integrated design
    both("integrated", basic)
    refuses("integrated", tall, r"no unknown inputs d")
    # Ch. 13: isolation
    for m in ("fault-subsets", "isolation-filter", "dos", "gos"):
        both(m, tall)
    for m in ("isolation-freq", "isolation-parity"):
        both(m, tall, seeds=(11,))
    out += [Case("isolation-parity", "designs", basic, DT, seeds=(11,)),
            Case("isolation-freq", "designs", tall, CT, seeds=(42,))]
    both("dos-modified", basic)
    refuses("dos-modified", sensors, r"no fault-free output")
    for m in ("dos", "gos"):
        refuses(m, process, r"no sensor or actuator faults")
    both("structure-bank", tall, options={"structure": [[1, 0], [0, 1]]})
    both("isolation-geometric", process, seeds=(11,))  # seed 42: unstable transmission zeros (a refusal)
    refuses("isolation-geometric", basic, r"F_f ≠ 0")
    # Ch. 14: identification
    for m in ("fid-derivative", "fid-uio", "fid-two-step"):
        both(m, tall)
    both("fid-optimal", tall, seeds=(11,))
    out.append(Case("fid-optimal", "designs", tall, DT, seeds=(42,)))
    both("fid-pfi", sensors)
    refuses("fid-pfi", basic, r"rank F_f = 1 < k_f = 2")
    both("fid-lcf", wide)
    refuses("fid-lcf", tall, r"m = 3 ≠ k_f = 2")
    out.append(Case("fid-optimal-h2", "designs", basic, DT))
    refuses("fid-optimal-h2", basic, r"singular H2 problem")
    both("fid-size", sensors)
    refuses("fid-size", basic, r"fault channels are not isolated")
    out += [Case("fid-weighted", "designs", sensors, CT, {"weighting": {"num": [1.0], "den": [1.0, 1.0]}}),
            Case("fid-weighted", "designs", sensors, DT, {"weighting": {"num": [0.1], "den": [1.0, -0.9]}})]
    refuses("fid-weighted", basic, r"fault channels are not isolated")
    return out


CASES = _cases()
#: contract violations found by this test (case id → the measured violation); xfail(strict=True)
KNOWN: dict[str, str] = {}


def _seeds(case: Case) -> list[int]:
    if case.seeds is not None:
        return list(case.seeds)
    count = 1 if case.slow else max(1, round(2 * min(BUDGET, 1.0)))
    return [11 + 31 * i for i in range(count)]


def _params(expect):
    out = []
    for c in CASES:
        if c.expect != expect:
            continue
        marks = [pytest.mark.slow] if c.slow else []
        if c.id in KNOWN:
            marks.append(pytest.mark.xfail(strict=True, reason=KNOWN[c.id]))
        out.append(pytest.param(c, id=c.id, marks=marks))
    return out


# ---- independent composition ---------------------------------------------------------------------

def _zoh(A, B, ts):
    n, k = A.shape[0], B.shape[1]
    M = np.zeros((n + k, n + k))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * ts)
    return E[:n, :n], E[:n, n:]


@dataclass
class Composition:
    """The plant [u; d; f] → y in the generator's domain and the exported generator [u; y] → r."""

    A: np.ndarray
    B: np.ndarray  # [B, E_d, E_f]
    C: np.ndarray
    D: np.ndarray  # [D, F_d, F_f]
    gen: dict
    ku: int
    kd: int
    ts: float | None

    @classmethod
    def of(cls, plant, gen):
        A, B = plant.A, np.hstack([plant.B, plant.Ed, plant.Ef])
        ts = None if gen["domain"] == "continuous" else float(gen["ts"])
        assert ts is None or plant.domain == "continuous" or math.isclose(ts, plant.ts), "generator and plant ts differ"
        assert ts is not None or plant.domain == "continuous", "a continuous generator for a discrete plant"
        if ts is not None and plant.domain == "continuous":
            A, B = _zoh(A, B, ts)
        g = {k: np.atleast_2d(np.asarray(gen[k], float)) for k in "ABCD"}
        ng, ni, no = len(gen["A"]), len(gen["inputs"]), len(gen["outputs"])
        g = {"A": g["A"].reshape(ng, ng), "B": g["B"].reshape(ng, ni), "C": g["C"].reshape(no, ng),
             "D": g["D"].reshape(no, ni)}
        return cls(A, B, plant.C, np.hstack([plant.D, plant.Fd, plant.Ff]), g, plant.ku, plant.kd, ts)

    @staticmethod
    def _tf(A, B, C, D, p):
        """C (pI − A)⁻¹ B + D at one point, or stacked at an array of points."""
        p = np.asarray(p, complex)
        if A.shape[0] == 0:
            return np.broadcast_to(D.astype(complex), p.shape + D.shape)
        M = p[..., None, None] * np.eye(A.shape[0]) - A
        return C @ np.linalg.solve(M, np.broadcast_to(B, p.shape + B.shape)) + D

    def at(self, p):
        """(G_r,y, G_r,u, G_y,[u d f]) at the point p."""
        g = self.gen
        Gr = self._tf(g["A"], g["B"], g["C"], g["D"], p)
        return Gr[..., self.ku:], Gr[..., :self.ku], self._tf(self.A, self.B, self.C, self.D, p)

    def block(self, p, cols):
        """R(p) = G_r,y G_y,cols (a disturbance or fault block; cols index [d f])."""
        Gry, _, G = self.at(p)
        return Gry @ G[..., [self.ku + c for c in cols]]

    def at_infinity(self, cols):
        return self.gen["D"][:, self.ku:] @ self.D[:, [self.ku + c for c in cols]]

    @property
    def discrete(self) -> bool:
        return self.ts is not None

    def point(self, w):
        return np.exp(1j * w * self.ts) if self.discrete else 1j * w

    def grid(self):
        if self.discrete:
            nyq = math.pi / self.ts
            return np.union1d(np.linspace(0.0, nyq, GRID), np.logspace(math.log10(nyq) - 5, math.log10(nyq), GRID))
        lam = np.abs(np.concatenate([np.linalg.eigvals(self.A), np.linalg.eigvals(self.gen["A"])
                                     if self.gen["A"].size else []]))
        lam = lam[lam > 1e-12]
        lo, hi = (lam.min(), lam.max()) if lam.size else (1.0, 1.0)
        return np.concatenate([[0.0], np.logspace(math.log10(lo) - 3, math.log10(hi) + 3, GRID)])

    def sweep(self, cols, which: str) -> float:
        """sup σ_max (which = "max") or inf σ_min (which = "min", over min(rows, cols) values) of the block."""
        if not cols:
            return 0.0
        w = self.grid()

        def sv(x):
            s = np.linalg.svd(self.block(self.point(x), cols), compute_uv=False)
            return s[..., 0] if which == "max" else s[..., -1]

        sign = -1.0 if which == "max" else 1.0
        vals = sign * sv(w)  # minimised
        best = float(vals.min())
        inner = np.flatnonzero((vals[1:-1] <= vals[:-2]) & (vals[1:-1] <= vals[2:])) + 1
        for i in [int(np.argmin(vals)), *inner[np.argsort(vals[inner])][:10]]:  # refine the best local extrema
            lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
            r = minimize_scalar(lambda x: sign * sv(x), bounds=(lo, hi), method="bounded",
                                options={"xatol": 1e-10 * max(hi, 1.0)})
            best = min(best, float(r.fun))
        best = sign * best
        if not self.discrete:  # ω → ∞
            s = np.linalg.svd(self.at_infinity(cols), compute_uv=False)
            best = max(best, s[0]) if which == "max" else min(best, s[-1])
        return float(best)

    def h2(self, cols, dynamic: bool) -> float:
        """‖R‖₂ of the composed realisation (Lyapunov); ``dynamic``: without the feedthrough R(∞)."""
        g, ku = self.gen, self.ku
        n, ng = self.A.shape[0], g["A"].shape[0]
        Bgy, Dgy = g["B"][:, ku:], g["D"][:, ku:]
        Bw, Dw = self.B[:, [ku + c for c in cols]], self.D[:, [ku + c for c in cols]]
        Ac = np.block([[self.A, np.zeros((n, ng))], [Bgy @ self.C, g["A"]]])
        Bc = np.vstack([Bw, Bgy @ Dw])
        Cc = np.hstack([Dgy @ self.C, g["C"]])
        Dc = np.zeros_like(Dgy @ Dw) if dynamic else Dgy @ Dw
        if self.discrete:
            P = solve_discrete_lyapunov(Ac, Bc @ Bc.T)
            return math.sqrt(max(float(np.trace(Cc @ P @ Cc.T + Dc @ Dc.T)), 0.0))
        if np.any(Dc):
            return math.inf
        P = solve_continuous_lyapunov(Ac, -Bc @ Bc.T)
        return math.sqrt(max(float(np.trace(Cc @ P @ Cc.T)), 0.0))


def _test_points(comp: Composition, rng, k: int = 8):
    """Points on the frequency axis (unit circle) and off it, away from the poles."""
    w = comp.grid()
    on = [comp.point(x) for x in rng.choice(w[1:], k // 2)]
    if comp.discrete:
        off = list(np.exp(1j * rng.uniform(0.05, math.pi - 0.05, k // 2)) * rng.uniform(0.7, 1.3, k // 2))
    else:
        sc = float(np.median(np.abs(np.linalg.eigvals(comp.A))))
        off = list(sc * rng.uniform(0.1, 10, k // 2) * np.exp(1j * rng.uniform(0.1, math.pi - 0.1, k // 2)))
    return on + off


def _close(claimed, value, what: str, scale: float):
    assert claimed is not None and math.isfinite(float(claimed)), f"{what}: claimed {claimed!r}"
    err = abs(float(claimed) - value)
    assert err <= max(RTOL_INDEX * abs(value), scale), (
        f"{what}: claimed {float(claimed):.6g}, recomputed {value:.6g} (relative {err / max(abs(value), 1e-300):.2e} > "
        f"{RTOL_INDEX:g}, absolute floor {scale:.1e})")


def _check_indices(comp: Composition, plant, checks: dict, indices: dict, method: str, factor: float = 1.0) -> list[str]:
    """Every reported and claimed index against the sweep / Lyapunov recomputation; returns the names checked.

    ``indices`` are of the exported (scaled) generator; the method's own claims in ``checks`` are of the
    generator as designed, before the residual scaling by ``factor`` (``outcome.scaling["factor"]``): a claimed
    norm times ``factor`` must equal the recomputation, a claimed ratio (J_) is scale-free."""
    d, f = list(range(plant.kd)), [plant.kd + f.column for f in plant.additive_faults]
    rd, rf = comp.sweep(d, "max"), comp.sweep(f, "max")
    hm = comp.sweep(f, "min") if f else 0.0
    scale = 1e-6 * max(rd, rf, 1e-300)  # an index within 1e-6 of the largest H∞ norm of zero is zero
    done = []
    if "Rd_hinf" in indices:
        _close(indices["Rd_hinf"], rd, "result.json Rd_hinf", scale)
        done.append("Rd_hinf")
    if isinstance(indices.get("Rd_h2"), float) and math.isfinite(indices["Rd_h2"]):
        _close(indices["Rd_h2"], comp.h2(d, dynamic=False), "result.json Rd_h2", scale)
        done.append("Rd_h2")
    for flt in plant.additive_faults:
        v = indices.get("faults", {}).get(flt.name, {}).get("hinf")
        if v is not None:
            _close(v, comp.sweep([plant.kd + flt.column], "max"), f"result.json faults.{flt.name}.hinf", scale)
            done.append(f"faults.{flt.name}.hinf")
    if "Rf_hminus" in indices:
        _close(indices["Rf_hminus"]["value"], hm, "result.json Rf_hminus", scale)
        done.append("Rf_hminus")
    claims = {"claimed_Rd_hinf": lambda: rd, "claimed_Sf_hinf": lambda: rf, "claimed_Sf_hminus": lambda: hm,
              "claimed_J_inf": lambda: rf / rd, "claimed_J_0": lambda: hm / rd, "nominal_fr_hinf": lambda: rf,
              "claimed_h2_dynamic": lambda: comp.h2(d, dynamic=True),
              "claimed_h2_dynamic_d": lambda: comp.h2(d, dynamic=True),
              "claimed_h2_dynamic_f": lambda: comp.h2(f, dynamic=True)}
    for key, value in claims.items():
        if isinstance(checks.get(key), float | int) and not isinstance(checks[key], bool) and math.isfinite(checks[key]):
            scaled = checks[key] * (1.0 if "J_" in key else factor)
            _close(scaled, value(), f"{method}: checks.{key} × scaling {factor:g}", scale if "J_" not in key else 1e-9)
            done.append(key)
    gamma = checks.get("certified_gamma_dr")
    if gamma is not None:  # a bound over the uncertainty holds for the nominal plant
        assert rd <= float(gamma) * factor * (1 + 1e-6), f"certified_gamma_dr = {gamma:.6g} < nominal ‖R_d‖∞ = {rd:.6g}"
        done.append("certified_gamma_dr")
    return done


# ---- the tests -----------------------------------------------------------------------------------

def _design(case: Case, seed: int):
    plant, sections = case.plant(seed, case.domain)
    spec = load_spec(plant_spec_dict(plant, method=case.method, **sections))
    return spec, design_one(spec, spec.designs[0], None, case.options or None)


@pytest.mark.parametrize("case", _params("designs"))
def test_designs_keep_the_contract(case):
    for seed in _seeds(case):
        spec, outcome = _design(case, seed)
        plant, gen = spec.plant, exported(spec, outcome)
        comp = Composition.of(plant, gen)
        lam = np.linalg.eigvals(comp.gen["A"]) if comp.gen["A"].size else np.zeros(0)
        margin = np.max(np.abs(lam)) - 1.0 if comp.discrete else np.max(lam.real, initial=-np.inf)
        assert lam.size == 0 or margin < 0, f"seed {seed}: generator unstable, eigenvalues {lam}"
        rng = np.random.default_rng(seed)
        worst = 0.0
        for p in _test_points(comp, rng):
            Gry, Gru, G = comp.at(p)
            Ru = Gru + Gry @ G[:, :plant.ku]
            ref = np.linalg.norm(Gry, 2) * np.linalg.norm(G[:, :plant.ku], 2)
            worst = max(worst, np.linalg.norm(Ru, 2) / max(ref, 1e-300))
        assert worst <= RTOL_U, f"seed {seed}: known input not decoupled, relative ‖R_u‖ = {worst:.2e} > {RTOL_U:g}"
        _check_indices(comp, plant, outcome.result.checks, outcome.result.indices, case.method,
                       float((outcome.scaling or {}).get("factor", 1.0)))


@pytest.mark.parametrize("case", _params("refuses"))
def test_refusals_name_the_condition(case):
    for seed in _seeds(case):
        with pytest.raises(MethodNotApplicable) as exc:
            _design(case, seed)
        e = exc.value
        assert e.exit_code == EXIT_NUMERICS == 3
        assert e.method == case.method and e.condition.strip(), e
        assert re.search(case.match, e.condition), f"condition {e.condition!r} does not match {case.match!r}"


def test_refusal_through_the_cli_exits_3(tmp_path):
    """``fdi export`` of a plant the method does not apply to: exit 3, the failed condition on stderr."""
    from click.testing import CliRunner
    from conftest import dump_spec

    from fdi_cli.cli import main

    plant, _ = wide(7, CT)
    path = dump_spec(plant_spec_dict(plant, method="uio"), tmp_path / "wide.yaml")
    res = CliRunner().invoke(main, ["export", str(path), "--json"])
    assert res.exit_code == 3, res.output
    assert re.search(r"method 'uio' does not apply: F_d ≠ 0", res.output + (res.stderr or "")), res.output


def test_every_method_has_a_case():
    covered = {c.method for c in CASES}
    names = {m.name for m in all_methods()}
    assert not names - covered, f"registered methods without a contract case: {sorted(names - covered)}"
    assert not covered - names, f"cases for unregistered methods: {sorted(covered - names)}"
    refuse_only = {m for m in covered if not any(c.method == m and c.expect == "designs" for c in CASES)}
    assert not refuse_only, f"methods that only refuse: {sorted(refuse_only)}"
