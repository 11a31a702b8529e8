"""Affine matrix expressions of LMI unknowns, assembled straight into the conic data of the solvers.

An LMI problem of Ding 2008, Ch. 7–8 (Sec. 7.1.7, the bounded real lemma blocks; Ch. 8, the robust designs) is
``min cᵀx`` over a few matrix unknowns subject to ``F_0 + Σ x_i F_i ⪰ 0`` blocks and scalar bounds. A general
modelling layer (cvxpy) canonicalises every such problem through a chain of reductions, which costs more than the
interior-point solve itself for the small, dense SDPs of the robust designs, and again for every re-solve. Here an
expression *is* its coefficient data: per unknown matrix a tensor (unknowns × rows × columns) and a constant, so that
the block algebra of :mod:`fdi_cli.analysis.brl` (``+``, ``@`` with constant matrices, ``.T``, scalar products,
:func:`bmat`) builds the coefficient matrices F_i directly, and :func:`conic_blocks` hands them to the solver.

The interface follows the subset of cvxpy the LMIs use (``Variable(shape, symmetric=...)``, ``>>``, ``<<``, ``>=``,
``<=``, :class:`Minimize`, :class:`Maximize`, ``.value``), so an LMI is written the same way for either; the solve and
its re-verification are :func:`fdi_cli.numerics.lmi.solve`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

_ids = itertools.count()


def _shape2(shape) -> tuple[int, int]:
    if len(shape) == 0:
        return 1, 1
    if len(shape) == 2:
        return int(shape[0]), int(shape[1])
    raise ValueError(f"affine expressions are scalars or matrices, got shape {shape}")  # programming error


class Affine:
    """An affine function of the unknowns: ``const + Σ_v Σ_k x_v[k] · terms[v][k]`` (shape ``shape``: () or
    (rows, columns)). ``terms`` maps each :class:`Variable` to its coefficient tensor (unknowns of v × rows ×
    columns)."""

    __array_ufunc__ = None  # numpy defers ``ndarray @ Affine``, ``ndarray + Affine`` … to the reflected methods

    def __init__(self, shape, const, terms):
        self.shape = tuple(shape)
        self.const = const
        self.terms = terms

    # -- construction helpers --------------------------------------------------------------------------------
    @staticmethod
    def lift(x) -> Affine:
        """``x`` as an expression (a constant when it is not one)."""
        if isinstance(x, Affine):
            return x
        a = np.asarray(x, dtype=float)
        if a.ndim == 1:
            raise ValueError("affine expressions take matrices, not vectors")  # programming error
        return Affine(a.shape, a.reshape(_shape2(a.shape)).copy(), {})

    def _map(self, f, shape) -> Affine:
        """The same linear map ``f`` applied to the constant and (batched) to every coefficient tensor."""
        return Affine(shape, f(self.const), {v: f(t) for v, t in self.terms.items()})

    # -- algebra ------------------------------------------------------------------------------------------------
    def _combine(self, other, sign: float) -> Affine:
        o = Affine.lift(other)
        shape2 = np.broadcast_shapes(_shape2(self.shape), _shape2(o.shape))
        shape = () if not (self.shape or o.shape) else shape2
        terms = {v: np.broadcast_to(t, (t.shape[0],) + shape2).copy() for v, t in self.terms.items()}
        for v, t in o.terms.items():
            t = sign * np.broadcast_to(t, (t.shape[0],) + shape2)
            terms[v] = terms[v] + t if v in terms else t
        return Affine(shape, np.broadcast_to(self.const + sign * o.const, shape2).copy(), terms)

    def __add__(self, other):
        return self._combine(other, 1.0)

    __radd__ = __add__

    def __sub__(self, other):
        return self._combine(other, -1.0)

    def __rsub__(self, other):
        return Affine.lift(other)._combine(self, -1.0)

    def __neg__(self):
        return self._map(lambda t: -t, self.shape)

    def __mul__(self, other):
        if isinstance(other, Affine):
            if other.terms and self.terms:
                raise ValueError("product of two unknown expressions is not affine")  # programming error
            if not other.terms:
                return self * (other.const if other.shape else float(other.const[0, 0]))
            return other * (self.const if self.shape else float(self.const[0, 0]))
        a = np.asarray(other, dtype=float)
        if a.ndim == 0:
            return self._map(lambda t: t * float(a), self.shape)
        if self.shape:  # elementwise with a matrix of the same shape
            return self._map(lambda t: t * a, self.shape)
        return self._map(lambda t: t[..., 0:1, 0:1] * a, a.shape)  # a scalar expression times a matrix

    __rmul__ = __mul__

    def __truediv__(self, other):
        return self * (1.0 / float(other))

    def __matmul__(self, other):
        if isinstance(other, Affine):
            if other.terms:
                raise ValueError("product of two unknown expressions is not affine")  # programming error
            other = other.const
        a = np.asarray(other, dtype=float)
        return self._map(lambda t: t @ a, (_shape2(self.shape)[0], a.shape[1]))

    def __rmatmul__(self, other):
        a = np.asarray(other, dtype=float)
        return self._map(lambda t: a @ t, (a.shape[0], _shape2(self.shape)[1]))

    @property
    def T(self) -> Affine:  # noqa: N802 - the transpose, as in numpy
        r, c = _shape2(self.shape)
        return self._map(lambda t: np.swapaxes(t, -1, -2), (c, r) if self.shape else ())

    def __getitem__(self, key):
        shape = np.empty(_shape2(self.shape))[key].shape
        return self._map(lambda t: t[(Ellipsis,) + (key if isinstance(key, tuple) else (key,))], shape)

    # -- constraints --------------------------------------------------------------------------------------------
    def __rshift__(self, other):  # self ⪰ other
        return Constraint("psd", self - other)

    def __lshift__(self, other):  # self ⪯ other
        return Constraint("psd", Affine.lift(other) - self)

    def __ge__(self, other):
        return Constraint("nonneg", self - other)

    def __le__(self, other):
        return Constraint("nonneg", Affine.lift(other) - self)

    __hash__ = object.__hash__

    # -- values ---------------------------------------------------------------------------------------------------
    def is_constant(self) -> bool:
        return not self.terms

    @property
    def value(self):
        """The value at the unknowns' values (after a solve; None before)."""
        out = self.const.copy()
        for v, t in self.terms.items():
            if v.x is None:
                return None
            out = out + np.tensordot(v.x, t, 1)
        return out if self.shape else float(out[0, 0])


class Variable(Affine):
    """An unknown matrix (``shape`` () for a scalar; ``symmetric``: n(n+1)/2 unknowns)."""

    def __init__(self, shape=(), symmetric: bool = False):
        r, c = _shape2(shape)
        if symmetric:
            if r != c:
                raise ValueError("a symmetric variable is square")  # programming error
            i, j = np.triu_indices(r)
            basis = np.zeros((i.size, r, r))
            basis[np.arange(i.size), i, j] = 1.0
            basis[np.arange(i.size), j, i] = 1.0
        else:
            basis = np.eye(r * c).reshape(r * c, r, c)
        super().__init__(shape, np.zeros((r, c)), {})
        self.terms = {self: basis}
        self.size = basis.shape[0]
        self.x: np.ndarray | None = None
        self.id = next(_ids)

    def load(self, x: np.ndarray | None) -> None:
        """Set the unknowns' values (x: the vector of its ``size`` unknowns)."""
        self.x = None if x is None else np.asarray(x, dtype=float)


def trace(expr) -> Affine:
    """The trace of a square expression (a scalar expression)."""
    e = Affine.lift(expr)
    return Affine((), np.trace(e.const).reshape(1, 1),
                  {v: np.trace(t, axis1=1, axis2=2)[:, None, None] for v, t in e.terms.items()})


def bmat(rows) -> Affine:
    """The block matrix of expressions / arrays (scalars as 1 × 1 blocks), as ``np.block``: each row of blocks is
    laid out on its own (the rows may split the columns differently, their widths must agree)."""
    rows = [[Affine.lift(b) for b in r] for r in rows]
    heights = [_shape2(r[0].shape)[0] for r in rows]
    W = sum(_shape2(b.shape)[1] for b in rows[0])
    H = sum(heights)
    r0 = np.cumsum([0] + heights)
    const = np.zeros((H, W))
    terms: dict = {}
    for i, r in enumerate(rows):
        c0 = np.cumsum([0] + [_shape2(b.shape)[1] for b in r])
        if c0[-1] != W:
            raise ValueError(f"block row {i} is {c0[-1]} wide, the first {W}")  # programming error
        for j, b in enumerate(r):
            sl = (slice(r0[i], r0[i + 1]), slice(c0[j], c0[j + 1]))
            const[sl] = b.const
            for v, t in b.terms.items():
                if v not in terms:
                    terms[v] = np.zeros((t.shape[0], H, W))
                terms[v][(slice(None),) + sl] = t
    return Affine((H, W), const, terms)


@dataclass
class Constraint:
    """``expr ⪰ 0`` (kind ``psd``, the symmetric part) or ``expr ≥ 0`` elementwise (``nonneg``)."""

    kind: str
    expr: Affine


@dataclass
class Minimize:
    expr: Affine

    sign = 1.0


@dataclass
class Maximize:
    expr: Affine

    sign = -1.0


@dataclass
class ConicBlocks:
    """The problem ``min cᵀx`` s.t. ``A_l x ≤ b_l`` (rows of the nonneg constraints) and
    ``G_k − Σ_j x[idx_k[j]] F_k[j] ⪰ 0`` per PSD block (``F`` = [(idx_k, F_k)], F_k: the unknowns it depends on ×
    n_k × n_k), over the ``variables`` stacked in order (``offsets``); ``offset``: the objective's constant."""

    c: np.ndarray
    offset: float
    Al: np.ndarray
    bl: np.ndarray
    F: list
    G: list
    variables: list
    offsets: list

    def load(self, x: np.ndarray | None) -> None:
        """Assign the solution vector ``x`` to the variables (None: clear them)."""
        for v, o in zip(self.variables, self.offsets):
            v.load(None if x is None else x[o:o + v.size])


def _compact(expr: Affine, index: dict) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the unknowns ``expr`` depends on, their coefficient tensor: those unknowns × rows × columns)."""
    r, c = _shape2(expr.shape)
    if not expr.terms:
        return np.zeros(0, dtype=int), np.zeros((0, r, c))
    idx = np.concatenate([np.arange(index[v], index[v] + v.size) for v in expr.terms])
    return idx, np.concatenate(list(expr.terms.values()))


def conic_blocks(objective, constraints) -> ConicBlocks:
    """The conic data of ``objective`` (:class:`Minimize` / :class:`Maximize` of a scalar expression) subject to
    ``constraints`` (:class:`Constraint`), in the form of :func:`fdi_cli.numerics.sdp.solve_blocks` (per PSD block
    the indices of the unknowns it depends on and their coefficient matrices)."""
    variables, index, m = [], {}, 0
    obj = Affine.lift(objective.expr)
    for e in [obj] + [k.expr for k in constraints]:
        for v in e.terms:
            if v not in index:
                index[v] = m
                variables.append(v)
                m += v.size
    c = np.zeros(m)
    idx, t = _compact(obj, index)
    c[idx] = objective.sign * t.reshape(-1)
    Al, bl, F, G = [], [], [], []
    for k in constraints:
        idx, coef = _compact(k.expr, index)
        const = k.expr.const
        if k.kind == "psd":
            G.append((const + const.T) / 2)
            F.append((idx, -(coef + np.swapaxes(coef, 1, 2)) / 2))
        else:
            rows = np.zeros((const.size, m))
            rows[:, idx] = -coef.reshape(idx.size, -1).T
            Al.append(rows)
            bl.append(const.ravel())
    Al = np.vstack(Al) if Al else np.zeros((0, m))
    bl = np.concatenate(bl) if bl else np.zeros(0)
    return ConicBlocks(c, objective.sign * float(obj.const[0, 0]), Al, bl, F, G, variables,
                       [index[v] for v in variables])


__all__ = ["Affine", "ConicBlocks", "Constraint", "Maximize", "Minimize", "Variable", "bmat", "conic_blocks", "trace"]
