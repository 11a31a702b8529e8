"""Whitelisted arithmetic expressions for nonlinear plant models (no Python ``eval``).

An expression may use numbers, known names, + - * / ** unary minus, comparisons inside
``where``-free arithmetic, and calls of a fixed set of numpy functions. Attribute access,
subscripts, lambdas, comprehensions, dunder names and any other call are rejected.
"""

from __future__ import annotations

import ast

FUNCTIONS = ("sqrt", "abs", "sign", "sin", "cos", "tan", "exp", "log", "tanh", "arctan", "arctan2",
             "minimum", "maximum")

_ALLOWED = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Name, ast.Load, ast.Constant, ast.Call,
            ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.USub, ast.UAdd)


class ExpressionError(ValueError):
    pass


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
