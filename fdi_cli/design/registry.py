"""The registry of design methods (``fdi methods``).

Each method module listed in ``_METHOD_MODULES`` defines a module-level list ``METHODS`` of
:class:`Method` objects (one module per method family).
A method declares its book section, its options as a schema :class:`~fdi_cli.spec.schema.Map`
(so they are validated with YAML paths like everything else) and its applicability conditions.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from fdi_cli.errors import MethodNotApplicable

_METHOD_MODULES = (
    "fdi_cli.design.observer_parity.fdf",
    "fdi_cli.design.optimal.h2",
    "fdi_cli.design.optimal.hinf_fi",
    "fdi_cli.design.optimal.hinf_hminus",
    "fdi_cli.design.identification.perfect",
    "fdi_cli.design.identification.constrained",
    "fdi_cli.design.identification.h2",
    "fdi_cli.design.identification.derivative",
    "fdi_cli.design.identification.optimal",
    "fdi_cli.design.integrated.far_fdr",
    "fdi_cli.design.isolation.banks",
    "fdi_cli.design.isolation.filter",
    "fdi_cli.design.isolation.geometric",
    "fdi_cli.design.isolation.parity_frequency",
    "fdi_cli.design.optimal.kalman",
    "fdi_cli.design.optimal.lmi_tradeoff",
    "fdi_cli.design.observer_parity.observers",
    "fdi_cli.design.observer_parity.parity",
    "fdi_cli.design.robust.hminus_polytopic",
    "fdi_cli.design.optimal.robust_parity",
    "fdi_cli.design.robust.refmodel",
    "fdi_cli.design.robust.stochastic",
    "fdi_cli.design.robust.stochastic_mean_variance",
    "fdi_cli.design.optimal.ud_approx",
    "fdi_cli.design.decoupling.ui_freq",
    "fdi_cli.design.decoupling.ui_parity",
    "fdi_cli.design.decoupling.uido_gefang",
    "fdi_cli.design.decoupling.uifdf_geometric",
    "fdi_cli.design.decoupling.uifdf_eigen",
    "fdi_cli.design.decoupling.uio",
    "fdi_cli.design.optimal.unified",
)


def _method_modules() -> tuple[str, ...]:
    return _METHOD_MODULES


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
