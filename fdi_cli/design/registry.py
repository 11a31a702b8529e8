"""The registry of design methods (``fdi methods``).

Each method module of :mod:`fdi_cli.design` that defines a module-level list ``METHODS`` of
:class:`Method` objects is discovered automatically (one module per method family).
A method declares its book section, its options as a schema :class:`~fdi_cli.spec.schema.Map`
(so they are validated with YAML paths like everything else) and its applicability conditions.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from fdi_cli.errors import MethodNotApplicable

_NOT_METHODS = {"base", "registry", "options", "internal", "observer_forms"}


def _method_modules() -> list[str]:
    import pkgutil

    import fdi_cli.design as pkg

    return sorted(f"fdi_cli.design.{m.name}" for m in pkgutil.iter_modules(pkg.__path__)
                  if not m.name.startswith("_") and m.name not in _NOT_METHODS)


@dataclass(frozen=True)
class Method:
    name: str
    section: str  # "Ding 2008, Sec. 5.4"
    summary: str
    options: object  # fdi_cli.spec.schema.Map
    conditions: str  # human-readable applicability conditions
    applies: Callable  # (plant) -> None if applicable, else the failed condition (str)
    design: Callable  # (plant, options: dict) -> DesignResult
    priority: int = 0  # larger is preferred when the spec names no method
    uses_uncertainty: bool = False  # designs for the declared model uncertainty (Ch. 8)


def all_methods() -> list[Method]:
    out = []
    for mod in _method_modules():
        out.extend(getattr(importlib.import_module(mod), "METHODS", []))
    names = [m.name for m in out]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise RuntimeError(f"design methods registered twice: {sorted(dup)}")
    return out


def method_names() -> list[str]:
    return [m.name for m in all_methods()]


def get_method(name: str) -> Method:
    for m in all_methods():
        if m.name == name:
            return m
    raise KeyError(name)


def applicable_methods(plant) -> list[Method]:
    return [m for m in all_methods() if m.applies(plant) is None]


def choose_method(plant) -> Method:
    """The best applicable method (highest priority) for a spec that names none."""
    ok = sorted(applicable_methods(plant), key=lambda m: -m.priority)
    if not ok:
        reasons = "; ".join(f"{m.name}: {m.applies(plant)}" for m in all_methods())
        raise MethodNotApplicable("auto", f"no registered method applies ({reasons})")
    return ok[0]


def check_applies(method: Method, plant) -> None:
    reason = method.applies(plant)
    if reason is not None:
        others = [m.name for m in applicable_methods(plant) if m.name != method.name]
        raise MethodNotApplicable(method.name, reason, others)
