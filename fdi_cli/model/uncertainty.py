"""Typed model uncertainty of a plant (Ding 2008, Sec. 8.1, eqs. (8.5), (8.12)–(8.13), (8.35), (8.54)).

Three kinds, built from the validated spec dict by :func:`from_spec` (``Spec.uncertainty`` is
``{"kind": ..., ...matrices}``, see ``fdi_cli/spec/format.py`` UNCERTAINTY):

* :class:`NormBounded` — ``[ΔA ΔB ΔE_d; ΔC ΔD ΔF_d] = [E; F] Δ(t) [G H J]`` with
  **σ_max(Δ) ≤ bound** (spec key ``bound``; the book is inconsistent, (8.13) vs Remark 8.2). Every LMI uses the normalised form ``Δ̄ᵀΔ̄ ≤ I`` obtained by **multiplying**
  G, H, J by the σ_max bound (:attr:`NormBounded.Gs` …); a bound given on ΔᵀΔ (``bound_on="DtD"``)
  is converted with a square root.
* :class:`Polytopic` — the plant lies in the convex hull of the vertex plants. **The spec gives
  absolute vertex matrices** (omitted matrices = nominal), so the book's deltas of (8.5) are
  ``A_i = A_vertex − A`` (:meth:`Polytopic.deltas`).
* :class:`Stochastic` — ``A + Σ_i p_i(k) A_i`` (and B, C, D, E_d, F_d) with zero-mean, white,
  mutually independent scalar p_i of **variance** σ_i² (the book's diag(σ_1..σ_l) in (8.54) is a
  garble: it uses σ_i² as the variance everywhere).
* :class:`ParametricBox` — ``ΔM = Σ_j θ_j M_j`` with box bounds θ_j ∈ [lo_j, hi_j] (one-parameter
  affine models are its special case, e.g. vehicle C'_αV, Ex. 8.3 / (3.79)); it expands to the 2^p
  box corners (:meth:`ParametricBox.to_polytopic`) or, for p_j uniform on its interval, to a
  stochastic model with variance (hi − lo)²/12 around the box centre
  (:meth:`ParametricBox.to_stochastic`).

Every object is also a read-only mapping over the spec-style dict (``U["kind"]``, ``U["E"]``,
``U.get("vertices")``), so code written for the raw spec dict (``fdi_cli.evaluation``) keeps working
when the loader puts the typed object on ``plant.meta["uncertainty"]``.

Sampling for simulation returns :class:`fdi_cli.model.plant.Plant` objects
(``dataclasses.replace(plant, A=..., ...)``): polytope vertices and points uniform in the weight
simplex (Dirichlet(1)), norm-bounded Δ uniform in {σ_max(Δ) ≤ bound} (plus boundary points with all
singular values equal to the bound), stochastic realisations of one step.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from fdi_cli.errors import SpecError
from fdi_cli.numerics.stability import is_stable

#: plant attribute of each perturbable matrix (spec key -> Plant field)
_KEYS = ("A", "B", "C", "D", "Ed", "Fd")


def _dims(plant) -> dict:
    n, m, ku, kd = plant.n, plant.m, plant.ku, plant.kd
    return {"A": (n, n), "B": (n, ku), "C": (m, n), "D": (m, ku), "Ed": (n, kd), "Fd": (m, kd)}


def _arr(M, shape, path: str):
    """Matrix of ``shape`` from spec data; vectors are reshaped when the size fits."""
    A = np.asarray(M, dtype=float)
    if A.size == shape[0] * shape[1] and (A.ndim < 2 or A.shape == shape or 1 in shape):
        return A.reshape(shape)
    if A.shape != shape:
        raise SpecError(path, f"expected a {shape[0]}x{shape[1]} matrix, got "
                              f"{'x'.join(str(s) for s in A.shape) or 'a scalar'}")
    return A


class _MappingMixin(Mapping):
    """Read-only dict view (spec-style keys) for code written against the raw spec dict."""

    def as_dict(self) -> dict:  # pragma: no cover - overridden
        raise NotImplementedError

    def __getitem__(self, key):
        return self.as_dict()[key]

    def __iter__(self):
        return iter(self.as_dict())

    def __len__(self):
        return len(self.as_dict())

    __eq__ = object.__eq__  # identity: the arrays make value equality ambiguous
    __hash__ = object.__hash__


# ------------------------------------------------------------------------------------------------
# norm-bounded
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class NormBounded(_MappingMixin):
    """``[ΔA ΔB ΔE_d; ΔC ΔD ΔF_d] = [E; F] Δ [G H J]``, σ_max(Δ) ≤ ``bound`` (Ding 2008 (8.12)–(8.13)).

    ``E`` n×q, ``F`` m×q, Δ q×p, ``G`` p×n, ``H`` p×k_u, ``J`` p×k_d.
    """

    E: np.ndarray
    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    J: np.ndarray
    bound: float  # σ_max(Δ) ≤ bound
    kind: str = field(default="norm_bounded", init=False)

    @property
    def q(self) -> int:
        return self.E.shape[1]

    @property
    def p(self) -> int:
        return self.G.shape[0]

    # normalised factors (Δ̄ᵀΔ̄ ≤ I): multiply G, H, J by the σ_max bound (Remark 8.2)
    @property
    def Gs(self) -> np.ndarray:
        return self.bound * self.G

    @property
    def Hs(self) -> np.ndarray:
        return self.bound * self.H

    @property
    def Js(self) -> np.ndarray:
        return self.bound * self.J

    def as_dict(self) -> dict:
        return {"kind": self.kind, "E": self.E, "F": self.F, "G": self.G, "H": self.H, "J": self.J,
                "bound": self.bound}

    def describe(self) -> str:
        return (f"norm-bounded: [ΔA ΔB ΔE_d; ΔC ΔD ΔF_d] = [E; F] Δ [G H J], Δ {self.q}x{self.p}, "
                f"σ_max(Δ) ≤ {self.bound:g} (equivalently ΔᵀΔ ≤ {self.bound ** 2:g} I)")

    def perturbed(self, plant, Delta: np.ndarray):
        """The plant for one constant Δ (no bound check)."""
        Delta = np.asarray(Delta, float).reshape(self.q, self.p)
        EF = np.vstack([self.E, self.F])
        dM = EF @ Delta @ np.hstack([self.G, self.H, self.J])
        n, ku = plant.n, plant.ku
        dA, dB, dEd = dM[:n, :n], dM[:n, n:n + ku], dM[:n, n + ku:]
        dC, dD, dFd = dM[n:, :n], dM[n:, n:n + ku], dM[n:, n + ku:]
        return replace(plant, A=plant.A + dA, B=plant.B + dB, Ed=plant.Ed + dEd, C=plant.C + dC,
                       D=plant.D + dD, Fd=plant.Fd + dFd)

    def sample_deltas(self, count: int, rng: np.random.Generator, boundary_fraction: float = 0.25) -> list:
        """``count`` matrices Δ with σ_max(Δ) ≤ bound: a fraction on the boundary (Δ = bound·U Vᵀ, all
        singular values at the bound) and the rest uniform in the σ_max ball (rejection from the
        Frobenius ball of radius bound·√min(p, q))."""
        q, p, b = self.q, self.p, self.bound
        nb = int(round(boundary_fraction * count))
        out = []
        for _ in range(nb):
            X = rng.standard_normal((q, p))
            U, _, Vt = np.linalg.svd(X, full_matrices=False)
            out.append(b * U @ Vt)
        r = b * math.sqrt(min(p, q))
        while len(out) < count:
            X = rng.standard_normal((count, q, p))
            X /= np.linalg.norm(X, axis=(1, 2), keepdims=True)
            X *= r * rng.uniform(0, 1, (count, 1, 1)) ** (1.0 / (q * p))
            ok = np.linalg.norm(X, 2, axis=(1, 2)) <= b * (1 + 1e-12)
            out.extend(list(X[ok]))
        return out[:count]

    def sample(self, plant, count: int, rng: np.random.Generator) -> list:
        """``count`` plants with constant Δ, σ_max(Δ) ≤ bound (see :meth:`sample_deltas`)."""
        return [self.perturbed(plant, D) for D in self.sample_deltas(count, rng)]

    def extended_disturbance(self, plant, weight: float = 1.0):
        """Sec. 8.2, (8.17)–(8.18): the plant with d̃ = [φ; d], E_d̃ = [w·E, E_d], F_d̃ = [w·F, F_d]
        (φ = Δ̄ Ḡ x + …; ``weight`` w defaults to 1 as in the book)."""
        return replace(plant, Ed=np.hstack([weight * self.E, plant.Ed]), Fd=np.hstack([weight * self.F, plant.Fd]),
                       disturbances=())


# ------------------------------------------------------------------------------------------------
# polytopic
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Polytopic(_MappingMixin):
    """Plant in Co{vertex plants} (Ding 2008 (8.5), (8.35)); vertex matrices are absolute.

    ``vertices`` is a tuple of dicts ``{"A": ..., "B": ..., ...}`` with *all* six matrices filled in
    (omitted ones were replaced by the nominal in :func:`from_spec`).
    """

    vertices: tuple
    kind: str = field(default="polytopic", init=False)

    @property
    def count(self) -> int:
        return len(self.vertices)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "vertices": [dict(v) for v in self.vertices]}

    def describe(self) -> str:
        return f"polytopic: plant in the convex hull of {self.count} vertex plants"

    def deltas(self, plant) -> list[dict]:
        """The book's vertex deltas (A_i, B_i, C_i, D_i, E_i, F_i) = vertex − nominal ((8.5))."""
        return [{k: v[k] - getattr(plant, k) for k in _KEYS} for v in self.vertices]

    def vertex_plants(self, plant) -> list:
        return [replace(plant, **{k: np.array(v[k]) for k in _KEYS}) for v in self.vertices]

    def combination(self, plant, beta: np.ndarray):
        """Σ β_i vertex_i for weights β ≥ 0, Σβ = 1."""
        beta = np.asarray(beta, float)
        kw = {k: sum(b * v[k] for b, v in zip(beta, self.vertices)) for k in _KEYS}
        return replace(plant, **kw)

    def sample(self, plant, count: int, rng: np.random.Generator, include_vertices: bool = True) -> list:
        """All vertices (if ``include_vertices``), then Dirichlet(1) points (uniform in the weight simplex)."""
        out = self.vertex_plants(plant) if include_vertices else []
        while len(out) < count:
            out.append(self.combination(plant, rng.dirichlet(np.ones(self.count))))
        return out

    def contains_nominal(self, plant, tol: float = 1e-9) -> bool:
        """Whether the nominal plant lies in the hull (LP-free test: least squares on the simplex)."""
        V = np.array([np.concatenate([np.ravel(v[k]) for k in _KEYS]) for v in self.vertices]).T
        x0 = np.concatenate([np.ravel(getattr(plant, k)) for k in _KEYS])
        from scipy.optimize import nnls

        Aeq = np.vstack([V, 1e3 * np.ones((1, V.shape[1]))])
        beq = np.concatenate([x0, [1e3]])
        beta, res = nnls(Aeq, beq)
        return res <= tol * max(1.0, np.linalg.norm(beq))


# ------------------------------------------------------------------------------------------------
# stochastic
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Stochastic(_MappingMixin):
    """``M + Σ_i p_i(k) M_i`` for M ∈ {A, B, C, D, E_d, F_d}, E p_i = 0, E p_i² = ``variances[i]``,
    p_i white and mutually independent (Ding 2008 (8.52)–(8.54), E p_i² = σ_i²)."""

    terms: tuple  # of dicts with all six matrices (zeros when omitted)
    variances: tuple
    kind: str = field(default="stochastic", init=False)

    @property
    def count(self) -> int:
        return len(self.terms)

    @property
    def stds(self) -> tuple:
        return tuple(math.sqrt(v) for v in self.variances)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "terms": [{**{k: t[k] for k in _KEYS}, "variance": s}
                                             for t, s in zip(self.terms, self.variances)]}

    def describe(self) -> str:
        return (f"stochastic: {self.count} zero-mean white parameters, variances "
                f"{', '.join(f'{v:g}' for v in self.variances)}")

    def realisation(self, plant, p: np.ndarray):
        """The plant for one parameter value p (one time step)."""
        kw = {k: getattr(plant, k) + sum(pi * t[k] for pi, t in zip(p, self.terms)) for k in _KEYS}
        return replace(plant, **kw)

    def sample_parameters(self, steps: int, rng: np.random.Generator, dist: str = "normal") -> np.ndarray:
        """(steps, l) white parameters of the declared variances (normal, or uniform with that variance)."""
        s = np.asarray(self.stds)
        if dist == "uniform":
            return rng.uniform(-1, 1, (steps, self.count)) * math.sqrt(3.0) * s
        return rng.standard_normal((steps, self.count)) * s

    def sample(self, plant, count: int, rng: np.random.Generator) -> list:
        """``count`` frozen realisations (for plots only: the model itself is time varying)."""
        return [self.realisation(plant, p) for p in self.sample_parameters(count, rng)]


# ------------------------------------------------------------------------------------------------
# parametric box (affine in θ) -> polytope or stochastic model
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ParametricBox(_MappingMixin):
    """``ΔM = Σ_j θ_j M_j``, θ_j ∈ [lower_j, upper_j] (affine parameter dependence, e.g. (3.79)–(3.80)).

    ``per_unit`` is a tuple (one per parameter) of dicts with the six per-unit matrices.
    Proposed spec form (to be added to ``format.py`` by the lead, see the module's issue report)::

        uncertainty:
          parametric:
            parameters:
              - {name: dC_aV, lower: -10000, upper: 0,
                 A: [[..]], B: [..], C: [[..]], D: [..]}      # per-unit matrices, omitted = 0
            as: polytopic            # or: stochastic (uniform θ: variance (upper-lower)²/12)
    """

    names: tuple
    lower: tuple
    upper: tuple
    per_unit: tuple
    kind: str = field(default="parametric", init=False)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "parameters": [
            {"name": nm, "lower": lo, "upper": hi, **{k: M[k] for k in _KEYS}}
            for nm, lo, hi, M in zip(self.names, self.lower, self.upper, self.per_unit)]}

    def describe(self) -> str:
        return "parametric: " + ", ".join(f"{nm} ∈ [{lo:g}, {hi:g}]" for nm, lo, hi in
                                         zip(self.names, self.lower, self.upper))

    def at(self, plant, theta):
        kw = {k: getattr(plant, k) + sum(t * M[k] for t, M in zip(theta, self.per_unit)) for k in _KEYS}
        return replace(plant, **kw)

    def to_polytopic(self, plant) -> Polytopic:
        """The 2^p box corners as absolute vertex plants (exact: the plant is affine in θ)."""
        verts = []
        for corner in itertools.product(*zip(self.lower, self.upper)):
            pv = self.at(plant, corner)
            verts.append({k: np.array(getattr(pv, k)) for k in _KEYS})
        return Polytopic(tuple(verts))

    def to_stochastic(self, plant):
        """(centre plant, Stochastic): θ_j uniform on its interval and white in time, i.e. the nominal is
        moved to the box centre and p_j = θ_j − centre_j has variance (upper − lower)²/12."""
        centre = [(lo + hi) / 2 for lo, hi in zip(self.lower, self.upper)]
        pc = self.at(plant, centre)
        var = tuple((hi - lo) ** 2 / 12.0 for lo, hi in zip(self.lower, self.upper))
        return pc, Stochastic(tuple({k: np.array(M[k]) for k in _KEYS} for M in self.per_unit), var)

    def sample(self, plant, count: int, rng: np.random.Generator) -> list:
        return self.to_polytopic(plant).sample(plant, count, rng)




# ------------------------------------------------------------------------------------------------
# building from the spec
# ------------------------------------------------------------------------------------------------


# ------------------------------------------------------------------------------------------------
# multimodel
# ------------------------------------------------------------------------------------------------
#: the matrices of one model of a :class:`Multimodel` (the plant's channel matrices, fault channels included)
_MODEL_KEYS = _KEYS + ("Ef", "Ff")
#: why the Ch. 8 LMI designs refuse a model set (they need one state vector shared by all models)
MULTIMODEL_REFUSAL = ("multimodel uncertainty: the models have no common state coordinates; use a nominal design "
                      "with a threshold over the models (threshold option plants: sampled enumerates them)")


@dataclass(frozen=True, eq=False)
class Multimodel(_MappingMixin):
    """A finite set of LTI models of the plant (Ding 2008, Sec. 8.1, the model set behind (8.5); thresholds over a
    model set, Sec. 9.2 and Sec. 11.3): each model has its own state dimension and coordinates, and the plant's
    inputs, outputs, disturbance and fault channels. ``models`` holds dicts with the eight matrices
    A, B, C, D, E_d, F_d, E_f, F_f; ``weights`` (Σ = 1) weight the models in a FAR over the set; ``nominal`` is
    the index of the model that is the nominal plant, or None."""

    models: tuple
    weights: tuple | None = None
    nominal: int | None = None
    kind: str = field(default="multimodel", init=False)

    @property
    def count(self) -> int:
        return len(self.models)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "models": [dict(mo) for mo in self.models], "weights": self.weights,
                "nominal": self.nominal}

    def describe(self) -> str:
        dims = sorted({mo["A"].shape[0] for mo in self.models})
        return (f"multimodel: {self.count} LTI models (state dimensions {', '.join(map(str, dims))})"
                + (", weighted" if self.weights else ""))

    def model_plants(self, plant) -> list:
        """Every model as a :class:`~fdi_cli.model.plant.Plant` with the plant's channels (states renamed). The
        process noise keeps the plant's covariance Q_w, so that every model is driven by the same exogenous signals;
        it enters through the plant's B_w in a model of the plant's state dimension (as E_f defaults) and not at all
        in a model of another dimension (no B_w in its coordinates is declared)."""
        out = []
        for mo in self.models:
            n = mo["A"].shape[0]
            Bw = plant.Bw if plant.Bw is None or n == plant.n else np.zeros((n, plant.Bw.shape[1]))
            out.append(replace(plant, **{k: np.array(mo[k]) for k in _MODEL_KEYS},
                               states=tuple(f"x{i + 1}" for i in range(n)), x0=None, Bw=Bw,
                               meta={**plant.meta, "uncertainty": None}))
        return out

    def sample(self, plant, count: int, rng: np.random.Generator) -> list:
        """All models, enumerated (not sampled), whatever ``count``: a FAR over the set needs each of them."""
        return self.model_plants(plant)


Uncertainty = NormBounded | Polytopic | Stochastic | ParametricBox | Multimodel


def _num(value, path: str, positive: bool = True, allow_zero: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SpecError(path, f"expected a number, got {value!r}") from None
    if not np.isfinite(x) or (positive and (x < 0 or (x == 0 and not allow_zero))):
        raise SpecError(path, f"expected a {'non-negative' if allow_zero else 'positive'} finite number, got {value!r}")
    return x


def from_spec(spec_uncertainty: dict | None, plant, path: str = "uncertainty") -> Uncertainty | None:
    """Typed uncertainty from the validated spec dict ``{"kind": ..., ...}`` (see module docstring).

    Accepts the loader's flattened form ``{"kind": "norm_bounded", "E": ..., ...}`` and the nested
    spec form ``{"norm_bounded": {...}}``. Raises :class:`~fdi_cli.errors.SpecError` (exit 2) naming
    the key for inconsistent declarations (shapes, a non-positive bound, a negative variance, a box
    with lower > upper, an unknown kind).
    """
    if spec_uncertainty is None:
        return None
    if isinstance(spec_uncertainty, (NormBounded, Polytopic, Stochastic, ParametricBox, Multimodel)):
        return spec_uncertainty
    u = dict(spec_uncertainty)
    kind = u.pop("kind", None)
    if kind is None:
        present = [k for k in ("norm_bounded", "polytopic", "stochastic", "parametric", "multimodel")
                   if u.get(k) is not None]
        if len(present) != 1:
            raise SpecError(path, "expected exactly one of norm_bounded, polytopic, stochastic"
                            + (f" (got {', '.join(present)})" if present else ""))
        kind = present[0]
        u = dict(u[kind])
    path = f"{path}.{kind}"
    parse = {"norm_bounded": _norm_bounded, "polytopic": _polytopic, "stochastic": _stochastic,
             "parametric": _parametric, "multimodel": _multimodel}.get(kind)
    if parse is None:
        raise SpecError(path, f"unknown uncertainty kind {kind!r} (expected norm_bounded, polytopic, stochastic, "
                              "parametric, multimodel)")
    return parse(u, plant, path)


def _norm_bounded(u: dict, plant, path: str) -> NormBounded:
    """The validated :class:`NormBounded`: E (n × q), F (m × q), G, H, J (p × n, ku, kd) and the bound on Δ."""
    n, m, ku, kd = plant.n, plant.m, plant.ku, plant.kd
    if u.get("E") is None:
        raise SpecError(f"{path}.E", "missing required key 'E' (state channel of Δ, n x q)")
    E = np.asarray(u["E"], float)
    E = E.reshape(n, -1) if E.size % max(n, 1) == 0 and E.ndim < 2 else E
    if E.ndim != 2 or E.shape[0] != n:
        raise SpecError(f"{path}.E", f"expected {n} rows (n states), got shape {E.shape}")
    q = E.shape[1]
    F = _arr(u["F"], (m, q), f"{path}.F") if u.get("F") is not None else np.zeros((m, q))
    ref = [k for k in ("G", "H", "J") if u.get(k) is not None]
    if not ref:
        raise SpecError(path, "expected at least one of G, H, J (the factor Δ multiplies)")
    cols = {"G": n, "H": ku, "J": kd}
    first = np.asarray(u[ref[0]], float)
    p = first.shape[0] if first.ndim == 2 else (1 if first.size == cols[ref[0]] else first.size)
    mats = {}
    for k in ("G", "H", "J"):
        mats[k] = _arr(u[k], (p, cols[k]), f"{path}.{k}") if u.get(k) is not None else np.zeros((p, cols[k]))
    if u.get("bound") is None:
        raise SpecError(f"{path}.bound", "missing required key 'bound' (σ_max(Δ) ≤ bound)")
    b = _num(u["bound"], f"{path}.bound")
    if u.get("bound_on") == "DtD":  # ΔᵀΔ ≤ δ I  ⇔  σ_max(Δ) ≤ √δ
        b = math.sqrt(b)
    elif u.get("bound_on") not in (None, "sigma_max"):
        raise SpecError(f"{path}.bound_on", f"expected sigma_max or DtD, got {u['bound_on']!r}")
    if not np.any(E) and not np.any(F):
        raise SpecError(f"{path}.E", "E and F are both zero: the declared uncertainty has no effect")
    if not any(np.any(mats[k]) for k in mats):
        raise SpecError(path, "G, H and J are all zero: the declared uncertainty has no effect")
    return NormBounded(E, F, mats["G"], mats["H"], mats["J"], b)


def _polytopic(u: dict, plant, path: str) -> Polytopic:
    """The validated :class:`Polytopic`: at least two vertices, each matrix given or the plant's."""
    dims = _dims(plant)
    vs = u.get("vertices")
    if not vs or len(vs) < 2:
        raise SpecError(f"{path}.vertices", "expected a list of at least 2 vertices")
    verts = []
    for i, v in enumerate(vs):
        if all(v.get(k) is None for k in _KEYS):
            raise SpecError(f"{path}.vertices[{i}]", "a vertex needs at least one matrix")
        vert = {}
        for k in _KEYS:
            vert[k] = (_arr(v[k], dims[k], f"{path}.vertices[{i}].{k}") if v.get(k) is not None
                       else np.array(getattr(plant, k), float))
            if not np.all(np.isfinite(vert[k])):
                raise SpecError(f"{path}.vertices[{i}].{k}", "non-finite entries")
        verts.append(vert)
    return Polytopic(tuple(verts))


def _stochastic(u: dict, plant, path: str) -> Stochastic:
    """The validated :class:`Stochastic`: terms of matrices (zero when not given) with a variance or std each."""
    dims = _dims(plant)
    ts = u.get("terms")
    if not ts:
        raise SpecError(f"{path}.terms", "expected a non-empty list of terms")
    terms, var = [], []
    for i, t in enumerate(ts):
        if all(t.get(k) is None for k in _KEYS):
            raise SpecError(f"{path}.terms[{i}]", "a term needs at least one matrix")
        terms.append({k: (_arr(t[k], dims[k], f"{path}.terms[{i}].{k}") if t.get(k) is not None
                          else np.zeros(dims[k])) for k in _KEYS})
        if t.get("variance") is not None and t.get("std") is not None:
            raise SpecError(f"{path}.terms[{i}]", "give either variance or std, not both")
        if t.get("variance") is not None:
            var.append(_num(t["variance"], f"{path}.terms[{i}].variance", allow_zero=True))
        elif t.get("std") is not None:
            var.append(_num(t["std"], f"{path}.terms[{i}].std", allow_zero=True) ** 2)
        else:
            raise SpecError(f"{path}.terms[{i}].variance", "missing required key 'variance' (of p_i; or give std)")
    return Stochastic(tuple(terms), tuple(var))


def _parametric(u: dict, plant, path: str) -> ParametricBox:
    """The validated :class:`ParametricBox`: named parameters with lower ≤ upper and their per-unit matrices."""
    dims = _dims(plant)
    ps = u.get("parameters")
    if not ps:
        raise SpecError(f"{path}.parameters", "expected a non-empty list of parameters")
    names, lo, hi, per = [], [], [], []
    for i, prm in enumerate(ps):
        pp = f"{path}.parameters[{i}]"
        a, b = _num(prm.get("lower"), f"{pp}.lower", positive=False), _num(prm.get("upper"), f"{pp}.upper",
                                                                           positive=False)
        if a > b:
            raise SpecError(f"{pp}.lower", f"lower = {a:g} exceeds upper = {b:g}")
        if all(prm.get(k) is None for k in _KEYS):
            raise SpecError(pp, "a parameter needs at least one per-unit matrix")
        names.append(prm.get("name") or f"theta{i + 1}")
        lo.append(a)
        hi.append(b)
        per.append({k: (_arr(prm[k], dims[k], f"{pp}.{k}") if prm.get(k) is not None else np.zeros(dims[k]))
                    for k in _KEYS})
    return ParametricBox(tuple(names), tuple(lo), tuple(hi), tuple(per))


#: the state-side matrices of a model, which a model of another state dimension must give
_STATE_SIDE = {"B": "the input matrix B", "Ed": "the disturbance entry matrix E_d", "Ef": "the fault entry matrix E_f"}


def _multimodel(u: dict, plant, path: str) -> Multimodel:
    """The validated :class:`Multimodel`: every model's shapes against its own state dimension (taken from its A)
    and the plant's channels. An omitted D, F_d, F_f is the plant's; an omitted B, E_d, E_f is the plant's when the
    model has the plant's state dimension, else required (unless the plant's is zero): never silently zero. A model
    given as a transfer matrix (``tf``) or a python-control system is realised in the plant's signal partition
    (:func:`fdi_cli.model.model_set.model_from`)."""
    from fdi_cli.model.model_set import model_from

    ms = u.get("models")
    if not ms or len(ms) < 2:
        raise SpecError(f"{path}.models", "expected a list of at least 2 models")
    m, ku, kd, kf = plant.m, plant.ku, plant.kd, plant.kf
    models = []
    for i, mo in enumerate(ms):
        pp = f"{path}.models[{i}]"
        given = model_from(mo, plant, pp)  # a transfer matrix or a python-control system (fdi_cli.model.model_set)
        if given is not None:
            bad = [k for k, M in given.items() if not np.all(np.isfinite(M))]
            if bad:
                raise SpecError(pp, f"non-finite entries in its realisation ({bad[0]})")
            models.append(given)
            continue
        for k in ("A", "C"):
            if mo.get(k) is None:
                raise SpecError(f"{pp}.{k}", f"missing required key '{k}' (or give the model as 'tf')")
        A = np.asarray(mo["A"], float)
        A = A.reshape(1, 1) if A.size == 1 else A
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
            raise SpecError(f"{pp}.A", f"expected a square matrix, got shape {A.shape}")
        n = A.shape[0]
        dims = {"A": (n, n), "B": (n, ku), "C": (m, n), "D": (m, ku), "Ed": (n, kd), "Fd": (m, kd),
                "Ef": (n, kf), "Ff": (m, kf)}
        model = {}
        for k, shape in dims.items():
            if mo.get(k) is not None:
                model[k] = _arr(mo[k], shape, f"{pp}.{k}")
            elif k in ("D", "Fd", "Ff") or n == plant.n:  # output side, or the plant's state dimension
                model[k] = np.array(getattr(plant, k), float)
            elif np.any(getattr(plant, k)):
                raise SpecError(f"{pp}.{k}", f"missing: the model has {n} states (the plant {plant.n}), so "
                                             f"{_STATE_SIDE[k]} in its coordinates is needed")
            else:
                model[k] = np.zeros(shape)
            if not np.all(np.isfinite(model[k])):
                raise SpecError(f"{pp}.{k}", "non-finite entries")
        models.append(model)
    weights = None
    if u.get("weights") is not None:
        w = [_num(x, f"{path}.weights[{j}]", allow_zero=True) for j, x in enumerate(u["weights"])]
        if len(w) != len(models):
            raise SpecError(f"{path}.weights", f"expected {len(models)} weights (one per model), got {len(w)}")
        if sum(w) <= 0:
            raise SpecError(f"{path}.weights", "the weights sum to zero")
        weights = tuple(x / sum(w) for x in w)
    nominal = u.get("nominal")
    if nominal is not None and not (isinstance(nominal, int) and 0 <= nominal < len(models)):
        raise SpecError(f"{path}.nominal", f"expected a model index 0..{len(models) - 1}, got {nominal!r}")
    return Multimodel(tuple(models), weights, nominal)


def get_uncertainty(plant) -> Uncertainty | None:
    """The typed uncertainty attached to ``plant.meta["uncertainty"]`` (a raw spec dict is converted)."""
    u = (getattr(plant, "meta", None) or {}).get("uncertainty")
    if u is None:
        return None
    return from_spec(u, plant)


def as_polytope(unc, plant) -> Polytopic | None:
    """Polytopic view of ``unc`` (parametric boxes expand to their corners), or None."""
    if isinstance(unc, Polytopic):
        return unc
    if isinstance(unc, ParametricBox):
        return unc.to_polytopic(plant)
    return None


def sample_plants(unc, plant, count: int, rng: np.random.Generator) -> list:
    """``count`` plants from the declared uncertainty (all vertices first for polytopes)."""
    return unc.sample(plant, count, rng)


def unstable_vertices(plant, unc) -> list[tuple[int, float]]:
    """(vertex index, spectral abscissa / radius) of every vertex plant that is not asymptotically stable."""
    poly = as_polytope(unc, plant)
    if poly is None:
        return []
    bad = []
    for i, pv in enumerate(poly.vertex_plants(plant)):
        ev = np.linalg.eigvals(pv.A)
        v = float(np.max(np.abs(ev))) if plant.discrete else float(np.max(ev.real))
        if not is_stable(ev, plant.discrete):
            bad.append((i, v))
    return bad


__all__ = ["MULTIMODEL_REFUSAL", "Multimodel", "NormBounded", "ParametricBox", "Polytopic", "Stochastic", "Uncertainty", "as_polytope", "from_spec",
           "get_uncertainty", "sample_plants", "unstable_vertices"]
