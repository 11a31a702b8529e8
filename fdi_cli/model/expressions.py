"""Whitelisted arithmetic expressions for nonlinear plant models (no Python ``eval``, no ``ast``).

An expression may use numbers, known names, ``+ - * / **``, unary ``±``, parentheses and calls of a
fixed set of numpy functions (:data:`FUNCTIONS`, each with its number of arguments). Everything else
(attributes, subscripts, strings, booleans, keywords, other calls, dunder names) is refused with
:class:`ExpressionError`. The parser is a small recursive-descent parser over a regular-expression
tokenizer: its cost is linear in the length of the text, chains of ``+ -`` and ``* /`` are kept flat
(a sum of 20000 terms is one node, not 20000 nested ones), and only real nesting (parentheses,
function arguments, unary signs, powers) recurses.

Limits (each refused with a message that states it):

* :data:`MAX_EXPRESSION_LENGTH` characters per expression;
* :data:`MAX_EXPRESSION_DEPTH` levels of nesting (split a deeper expression into ``definitions``);
* numbers written in an expression, and every part that depends on constants only (numbers and the
  spec's parameters, folded when compiled), must be finite and at most
  :data:`~fdi_cli.spec.schema.MAX_MAGNITUDE` in magnitude; a division by such a part that is zero is
  refused.
"""

from __future__ import annotations

import math
import operator
import re

import numpy as np

from fdi_cli.errors import ExpressionError
from fdi_cli.spec.schema import MAX_MAGNITUDE

MAX_EXPRESSION_LENGTH = 200_000  #: characters in one expression
MAX_EXPRESSION_DEPTH = 64  #: nesting levels (parentheses, function arguments, unary signs, powers)

_NP_FUNCTIONS = {
    "sqrt": (np.sqrt, 1), "abs": (np.abs, 1), "sign": (np.sign, 1), "sin": (np.sin, 1),
    "cos": (np.cos, 1), "tan": (np.tan, 1), "exp": (np.exp, 1), "log": (np.log, 1),
    "tanh": (np.tanh, 1), "arctan": (np.arctan, 1), "arctan2": (np.arctan2, 2),
    "minimum": (np.minimum, 2), "maximum": (np.maximum, 2),
}
FUNCTIONS = tuple(_NP_FUNCTIONS)


def _quote(text: str) -> str:
    return repr(text) if len(text) <= 80 else repr(text[:60] + " ...")


_TOKEN = re.compile(r"""\s*(?:
    (?P<num>(?:\d(?:_?\d)*(?:\.(?:\d(?:_?\d)*)?)?|\.\d(?:_?\d)*)(?:[eE][-+]?\d(?:_?\d)*)?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op>\*\*|//|[-+*/(),])
  | (?P<other>\S))""", re.X)
_KEYWORDS = {"True", "False", "None", "and", "or", "not", "if", "else", "lambda", "for", "in", "is", "import",
             "from", "await", "yield"}
_UNARY = {"-": operator.neg, "+": operator.pos}
_BINARY = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv, "**": np.power}
_REFUSED_CHAR = {".": "attribute access", "[": "subscripts", "'": "text constants", '"': "text constants",
                 "=": "comparisons and keywords", "<": "comparisons", ">": "comparisons", "!": "comparisons",
                 "%": "the operator %", "@": "the operator @", "&": "bitwise operators", "|": "bitwise operators",
                 "^": "bitwise operators", "~": "bitwise operators", ":": "slices and lambdas",
                 "{": "sets and dicts", "j": "complex numbers"}


def _tokens(text: str) -> list[tuple[str, str, int]]:
    """(kind, text, column) for every token, then ("end", "", len)."""
    out = []
    n = len(text)
    for m in _TOKEN.finditer(text):
        kind = m.lastgroup
        tok = m.group(kind)
        col = m.start(kind)
        if kind == "num":
            end = m.end()
            if end < n and (text[end].isalnum() or text[end] == "_"):
                what = "complex numbers" if text[end] in "jJ" else f"a number followed by {text[end]!r}"
                raise ExpressionError(f"not allowed in expressions: {what} (column {col + 1} of {_quote(text)})")
        elif kind == "other":
            what = _REFUSED_CHAR.get(tok, f"the character {tok!r}")
            raise ExpressionError(f"not allowed in expressions: {what} (column {col + 1} of {_quote(text)}); "
                                  f"use numbers, names, + - * / ** and {', '.join(FUNCTIONS)}")
        elif kind == "op" and tok == "//":
            raise ExpressionError(f"the operator // is not allowed in expressions ({_quote(text)}); use /")
        elif kind == "name" and tok in _KEYWORDS:
            if tok in ("True", "False", "None"):
                raise ExpressionError(f"only numeric constants are allowed, got {tok} in {_quote(text)}")
            raise ExpressionError(f"the keyword {tok!r} is not allowed in expressions ({_quote(text)})")
        out.append((kind, tok, col))
    out.append(("end", "", n))
    return out


class _Parser:
    """expr := term (('+'|'-') term)*;  term := unary (('*'|'/') unary)*;  unary := ('+'|'-')* power;
    power := primary ['**' unary];  primary := NUMBER | NAME | NAME '(' [expr (',' expr)*] ')' | '(' expr ')'.

    Nodes: ("num", x), ("name", id), ("call", id, [args]), ("unary", op, x), ("pow", a, b), and flat
    chains ("chain", first, [(op, x), ...]) for + - and * / (the same precedence and left-to-right order
    as Python)."""

    def __init__(self, text: str):
        self.text = text
        self.toks = _tokens(text)
        self.i = 0
        self.depth = 0

    def fail(self, message: str):
        col = self.toks[self.i][2] + 1
        return ExpressionError(f"not a valid expression: {message} at column {col} of {_quote(self.text)}")

    def peek(self) -> str:
        return self.toks[self.i][1]

    def take(self) -> tuple[str, str, int]:
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def enter(self):
        self.depth += 1
        if self.depth > MAX_EXPRESSION_DEPTH:
            raise ExpressionError(f"nested more than {MAX_EXPRESSION_DEPTH} levels deep (parentheses, function "
                                  f"arguments, unary signs and powers count) in {_quote(self.text)}; split it into "
                                  "definitions")

    def parse(self):
        if self.toks[0][0] == "end":
            raise ExpressionError("not a valid expression: it is empty")
        node = self.chain(("+", "-"), self.term)
        if self.toks[self.i][0] != "end":
            raise self.fail(f"unexpected {self.peek()!r}")
        return node

    def chain(self, ops, operand):
        first = operand()
        rest = []
        while self.toks[self.i][0] == "op" and self.peek() in ops:
            op = self.take()[1]
            rest.append((op, operand()))
        return ("chain", first, rest) if rest else first

    def term(self):
        return self.chain(("*", "/"), self.unary)

    def unary(self):
        signs = []
        while self.toks[self.i][0] == "op" and self.peek() in _UNARY:
            self.enter()
            signs.append(self.take()[1])
        node = self.power()
        for s in reversed(signs):
            node = ("unary", s, node)
            self.depth -= 1
        return node

    def power(self):
        base = self.primary()
        if self.toks[self.i][0] == "op" and self.peek() == "**":
            self.take()
            self.enter()
            base = ("pow", base, self.unary())
            self.depth -= 1
        return base

    def primary(self):
        kind, tok, _ = self.toks[self.i]
        if kind == "num":
            self.take()
            return ("num", tok)
        if kind == "name":
            self.take()
            if self.peek() != "(" or self.toks[self.i][0] != "op":
                return ("name", tok)
            self.take()
            self.enter()
            args = []
            if self.peek() != ")":
                args.append(self.chain(("+", "-"), self.term))
                while self.peek() == ",":
                    self.take()
                    args.append(self.chain(("+", "-"), self.term))
            if self.peek() != ")":
                raise self.fail(f"expected ',' or ')' in the arguments of {tok}(), got {self.peek() or 'the end'!r}")
            self.take()
            self.depth -= 1
            return ("call", tok, args)
        if tok == "(" and kind == "op":
            self.take()
            self.enter()
            node = self.chain(("+", "-"), self.term)
            if self.peek() != ")":
                raise self.fail(f"expected ')', got {self.peek() or 'the end'!r}")
            self.take()
            self.depth -= 1
            return node
        raise self.fail(f"expected a number, a name or '(', got {tok or 'the end'!r}")


def parse_expression(text: str):
    """The syntax tree of ``text`` (see :class:`_Parser`); :class:`ExpressionError` if it is not one."""
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression as text, got {text!r}")
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise ExpressionError(f"the expression has {len(text)} characters; at most {MAX_EXPRESSION_LENGTH} are "
                              "accepted (split it into definitions)")
    return _Parser(text).parse()


# ---- compiler: syntax tree → tree of numpy closures (no ``eval``, no ``compile``) ---------------

class Compiled:
    """One compiled expression: ``value(env)`` evaluates it for a mapping name → float or array.

    The tree is built from the checked syntax tree only (names, numeric constants, + - * / **,
    unary ±, the fixed numpy functions); every operation broadcasts, so arrays of shape (runs,)
    evaluate all Monte Carlo runs at once. Sub-trees that depend on constants only (numbers and
    ``constants``, e.g. the spec's parameters) are folded at compile time.
    """

    __slots__ = ("text", "names", "fn", "constant")

    def __init__(self, text, names, fn, constant):
        self.text, self.names, self.fn, self.constant = text, names, fn, constant

    def value(self, env):
        return self.fn(env)


def _const(v):
    return (lambda env: v), v


class _Compiler:
    def __init__(self, text: str, names: set[str], constants: dict):
        self.text, self.names, self.constants = text, names, constants
        self.used: set[str] = set()

    def folded(self, value, what: str) -> tuple:
        v = float(value)
        if not math.isfinite(v) or abs(v) > MAX_MAGNITUDE:
            raise ExpressionError(f"{what} is {v!r} in {_quote(self.text)}; numbers and parts that depend on "
                                  f"constants only must be finite and at most {MAX_MAGNITUDE:g} in magnitude")
        return _const(v)

    def build(self, node):
        """(closure, folded constant value or None) for one node."""
        kind = node[0]
        if kind == "num":
            return self.folded(float(node[1].replace("_", "")), f"the number {_quote(node[1])}")
        if kind == "name":
            return self.name(node[1])
        if kind == "unary":
            op = _UNARY[node[1]]
            fa, ca = self.build(node[2])
            if ca is not None:
                return _const(op(ca))
            return (lambda env: op(fa(env))), None
        if kind == "pow":
            return self.binary("**", self.build(node[1]), self.build(node[2]))
        if kind == "chain":
            return self.chain(node[1], node[2])
        return self.call(node[1], node[2])

    def name(self, name: str):
        if name.startswith("__"):
            raise ExpressionError(f"name {name!r} is not allowed")
        if name in self.constants:
            return self.folded(self.constants[name], f"the parameter {name}")
        if name in self.names:
            self.used.add(name)
            return (lambda env: env[name]), None
        if name in _NP_FUNCTIONS:
            raise ExpressionError(f"the function {name} must be called, as in {name}(x), in {_quote(self.text)}")
        raise ExpressionError(f"unknown name {name!r} in {_quote(self.text)}")

    def divisor(self, sym: str, item):
        if sym == "/" and item[1] == 0.0:
            raise ExpressionError(f"division by a constant zero in {_quote(self.text)}")

    def binary(self, sym: str, a, b):
        op = _BINARY[sym]
        (fa, ca), (fb, cb) = a, b
        self.divisor(sym, b)
        if ca is not None and cb is not None:
            with np.errstate(all="ignore"):
                return self.folded(op(ca, cb), f"a constant part ({sym})")
        if cb is not None:
            return (lambda env: op(fa(env), cb)), None
        if ca is not None:
            return (lambda env: op(ca, fb(env))), None
        return (lambda env: op(fa(env), fb(env))), None

    def chain(self, first, rest):
        """``first op1 x1 op2 x2 ...`` left to right, with the values of Python's nested binary operations:
        a constant head is folded (or becomes the first closure), later steps run in one loop."""
        head = self.build(first)
        steps = []
        for sym, node in rest:
            item = self.build(node)
            if head[1] is not None:
                head = self.binary(sym, head, item)
            else:
                self.divisor(sym, item)
                steps.append((sym, item))
        if not steps:
            return head
        if len(steps) == 1:
            return self.binary(steps[0][0], head, steps[0][1])
        f0, ops = head[0], tuple((_BINARY[sym], f) for sym, (f, _) in steps)

        def fn(env):
            v = f0(env)
            for op, f in ops:
                v = op(v, f(env))
            return v

        return fn, None

    def call(self, name: str, args: list):
        if name not in _NP_FUNCTIONS:
            raise ExpressionError(f"call of {name!r} is not allowed; functions: {', '.join(FUNCTIONS)}")
        fun, arity = _NP_FUNCTIONS[name]
        if len(args) != arity:
            raise ExpressionError(f"{name}() takes {arity} argument{'s' if arity > 1 else ''}, got {len(args)} "
                                  f"in {_quote(self.text)}")
        parts = [self.build(a) for a in args]
        if all(c is not None for _, c in parts):
            with np.errstate(all="ignore"):
                return self.folded(fun(*[c for _, c in parts]), f"{name}() of constants")
        fs = [f for f, _ in parts]
        if arity == 1:
            f0 = fs[0]
            return (lambda env: fun(f0(env))), None
        f0, f1 = fs
        return (lambda env: fun(f0(env), f1(env))), None


def compile_expression(text: str, names: set[str], constants: dict | None = None) -> Compiled:
    """Parse ``text``, check it against the whitelist and compile it.

    ``names`` are the admissible variable names (states, inputs, faults, disturbance channels,
    ``t``, earlier definitions); ``constants`` (name → number, e.g. the spec's parameters) are folded
    in. The result evaluates with numpy broadcasting; nothing is passed to Python's ``eval``.
    """
    constants = dict(constants or {})
    comp = _Compiler(text, set(names), constants)
    fn, c = comp.build(parse_expression(text))
    return Compiled(text, frozenset(comp.used), fn, c)


def _compile_located(text, names, constants, source) -> Compiled:
    try:
        return compile_expression(text, names, constants)
    except ExpressionError as exc:
        exc.source = source
        raise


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
            comp = _compile_located(text, avail, self.constants, ("definitions", name))
            if comp.constant is not None:  # depends on parameters only: fold it
                self.constants[name] = comp.constant
                continue
            self.definitions.append((name, comp))
            deps[name] = frozenset(set().union(*[deps.get(u, {u}) for u in comp.names]) if comp.names else set())
            avail.add(name)
        self.targets = {}
        used = set()
        for name, text in targets.items():
            comp = _compile_located(text, avail, self.constants, ("targets", name))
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
