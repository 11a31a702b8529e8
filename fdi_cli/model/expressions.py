"""Whitelisted arithmetic expressions for nonlinear plant models (no Python ``eval``).

An expression may use numbers, known names, + - * / ** unary minus, comparisons inside
``where``-free arithmetic, and calls of a fixed set of numpy functions. Attribute access,
subscripts, lambdas, comprehensions, dunder names and any other call are rejected.
"""

from __future__ import annotations

import ast

from fdi_cli.errors import ExpressionError

FUNCTIONS = ("sqrt", "abs", "sign", "sin", "cos", "tan", "exp", "log", "tanh", "arctan", "arctan2",
             "minimum", "maximum")

_ALLOWED = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Name, ast.Load, ast.Constant, ast.Call,
            ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.USub, ast.UAdd)


def check_expression(text: str, names: set[str]) -> ast.Expression:
    """Parse ``text`` and verify every node and name; return the tree."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not a valid expression: {exc.msg} in {text!r}") from None
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED):
            raise ExpressionError(f"{type(node).__name__} is not allowed in expressions ({text!r}); "
                                  f"use numbers, names, + - * / ** and {', '.join(FUNCTIONS)}")
        if isinstance(node, ast.Constant) and not isinstance(node.value, int | float):
            raise ExpressionError(f"only numeric constants are allowed, got {node.value!r}")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS or node.keywords:
                name = node.func.id if isinstance(node.func, ast.Name) else "?"
                raise ExpressionError(f"call of {name!r} is not allowed; functions: {', '.join(FUNCTIONS)}")
        if isinstance(node, ast.Name):
            if node.id.startswith("__"):
                raise ExpressionError(f"name {node.id!r} is not allowed")
            is_func = any(isinstance(p, ast.Call) and p.func is node for p in ast.walk(tree))
            if not is_func and node.id not in names:
                raise ExpressionError(f"unknown name {node.id!r} in {text!r}")
    return tree


# ---- compiler: AST → tree of numpy closures (no ``eval``, no ``compile``) ------------------------

import operator  # noqa: E402

import numpy as np  # noqa: E402

_NP_FUNCTIONS = {
    "sqrt": (np.sqrt, 1), "abs": (np.abs, 1), "sign": (np.sign, 1), "sin": (np.sin, 1),
    "cos": (np.cos, 1), "tan": (np.tan, 1), "exp": (np.exp, 1), "log": (np.log, 1),
    "tanh": (np.tanh, 1), "arctan": (np.arctan, 1), "arctan2": (np.arctan2, 2),
    "minimum": (np.minimum, 2), "maximum": (np.maximum, 2),
}
assert set(_NP_FUNCTIONS) == set(FUNCTIONS)

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: np.power}
_UNOPS = {ast.USub: operator.neg, ast.UAdd: operator.pos}


class Compiled:
    """One compiled expression: ``value(env)`` evaluates it for a mapping name → float or array.

    The tree is built from the checked AST only (names, numeric constants, + - * / **, unary ±, the
    fixed numpy functions); every operation broadcasts, so arrays of shape (runs,) evaluate all
    Monte Carlo runs at once. Sub-trees that depend on constants only (numbers and ``constants``,
    e.g. the spec's parameters) are folded at compile time.
    """

    __slots__ = ("text", "names", "fn", "constant")

    def __init__(self, text, names, fn, constant):
        self.text, self.names, self.fn, self.constant = text, names, fn, constant

    def value(self, env):
        return self.fn(env)


def _const(v):
    return (lambda env: v), v


def _build(node, constants: dict, used: set):
    """(closure, folded constant value or None) for one AST node."""
    if isinstance(node, ast.Expression):
        return _build(node.body, constants, used)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, int | float):
            raise ExpressionError(f"only numeric constants are allowed, got {node.value!r}")
        return _const(float(node.value))
    if isinstance(node, ast.Name):
        if node.id.startswith("__"):
            raise ExpressionError(f"name {node.id!r} is not allowed")
        if node.id in constants:
            return _const(float(constants[node.id]))
        used.add(node.id)
        key = node.id
        return (lambda env: env[key]), None
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        op = _BINOPS[type(node.op)]
        fa, ca = _build(node.left, constants, used)
        fb, cb = _build(node.right, constants, used)
        if ca is not None and cb is not None:
            with np.errstate(all="ignore"):
                return _const(float(op(ca, cb)))
        if cb is not None:
            return (lambda env: op(fa(env), cb)), None
        if ca is not None:
            return (lambda env: op(ca, fb(env))), None
        return (lambda env: op(fa(env), fb(env))), None
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNOPS:
        op = _UNOPS[type(node.op)]
        fa, ca = _build(node.operand, constants, used)
        if ca is not None:
            return _const(float(op(ca)))
        return (lambda env: op(fa(env))), None
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in _NP_FUNCTIONS or node.keywords:
            raise ExpressionError("call of a function outside the whitelist")
        fun, arity = _NP_FUNCTIONS[node.func.id]
        if len(node.args) != arity:
            raise ExpressionError(f"{node.func.id}() takes {arity} argument(s), got {len(node.args)}")
        parts = [_build(a, constants, used) for a in node.args]
        if all(c is not None for _, c in parts):
            with np.errstate(all="ignore"):
                return _const(float(fun(*[c for _, c in parts])))
        fs = [f for f, _ in parts]
        if arity == 1:
            f0 = fs[0]
            return (lambda env: fun(f0(env))), None
        f0, f1 = fs
        return (lambda env: fun(f0(env), f1(env))), None
    raise ExpressionError(f"{type(node).__name__} is not allowed in expressions")


def compile_expression(text: str, names: set[str], constants: dict | None = None) -> Compiled:
    """Check ``text`` against the whitelist (:func:`check_expression`) and compile it.

    ``names`` are the admissible variable names (states, inputs, faults, disturbance channels,
    ``t``, earlier definitions); ``constants`` (name → number, e.g. the spec's parameters) are folded
    in. The result evaluates with numpy broadcasting; nothing is passed to Python's ``eval``.
    """
    constants = dict(constants or {})
    tree = check_expression(text, set(names) | set(constants))
    used: set[str] = set()
    fn, c = _build(tree, constants, used)
    return Compiled(text, frozenset(used), fn, c)


class ExpressionSystem:
    """Ordered definitions plus named target expressions, evaluated together (Ding 2008, Sec. 3.7:
    the benchmark nonlinear models are written this way in the spec's ``plant.nonlinear``).

    ``evaluate(env)`` adds the definitions to a copy of ``env`` in their order and returns the
    dict target → value (broadcast arrays or floats). ``uses(name)`` tells whether a variable is
    referenced by any expression (directly or through a definition).
    """

    def __init__(self, definitions: dict, targets: dict, variables: set[str], constants: dict | None = None):
        self.constants = dict(constants or {})
        avail = set(variables)
        self.definitions = []
        deps: dict[str, frozenset] = {}
        for name, text in (definitions or {}).items():
            comp = compile_expression(text, avail, self.constants)
            if comp.constant is not None:  # depends on parameters only: fold it
                self.constants[name] = comp.constant
                continue
            self.definitions.append((name, comp))
            deps[name] = frozenset(set().union(*[deps.get(u, {u}) for u in comp.names]) if comp.names else set())
            avail.add(name)
        self.targets = {}
        used = set()
        for name, text in targets.items():
            comp = compile_expression(text, avail, self.constants)
            self.targets[name] = comp
            for u in comp.names:
                used |= deps.get(u, {u})
        self._used = frozenset(used)
        self._def_fns = [(n, c.fn) for n, c in self.definitions]

    def uses(self, name: str) -> bool:
        return name in self._used

    @property
    def used(self) -> frozenset:
        return self._used

    def evaluate(self, env: dict) -> dict:
        env = dict(env)
        for name, fn in self._def_fns:
            env[name] = fn(env)
        return {name: comp.fn(env) for name, comp in self.targets.items()}
