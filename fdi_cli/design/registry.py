"""The registry of design methods (``fdi methods``), in the order of the book.

The design methods are grouped in families, one subpackage of :mod:`fdi_cli.design` per chapter of
Ding 2008 (:data:`FAMILIES`); each listed module defines a module-level list ``METHODS`` of :class:`Method`
objects. A method declares its book section, its options as a schema :class:`~fdi_cli.spec.schema.Map`
(so they are validated with YAML paths like everything else) and its applicability conditions; the
registry adds its chapter and family and lists every method in book order (chapter, then section number).
Method names are kebab-case; a renamed method keeps its old names as ``aliases``, which
:func:`get_method` resolves.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache

from fdi_cli.errors import MethodNotApplicable


@dataclass(frozen=True)
class Family:
    name: str  # the subpackage of fdi_cli.design
    chapter: int  # chapter of Ding 2008
    title: str  # the chapter's subject
    modules: tuple[str, ...]  # method modules, each with a list METHODS


FAMILIES: tuple[Family, ...] = (
    Family("observer_parity", 5, "Basic residual generation: fault detection filter, diagnostic observers, parity space", (
        "fdi_cli.design.observer_parity.fdf",
        "fdi_cli.design.observer_parity.observers",
        "fdi_cli.design.observer_parity.parity",
    )),
    Family("decoupling", 6, "Perfect unknown-input decoupling", (
        "fdi_cli.design.decoupling.ui_freq",
        "fdi_cli.design.decoupling.uifdf_eigen",
        "fdi_cli.design.decoupling.uifdf_geometric",
        "fdi_cli.design.decoupling.uido_gefang",
        "fdi_cli.design.decoupling.uio",
        "fdi_cli.design.decoupling.ui_parity",
    )),
    Family("optimal", 7, "Enhanced robustness against unknown inputs: optimal and approximate decoupling", (
        "fdi_cli.design.optimal.kalman",
        "fdi_cli.design.optimal.ud_approx",
        "fdi_cli.design.optimal.robust_parity",
        "fdi_cli.design.optimal.hinf_fi",
        "fdi_cli.design.optimal.h2",
        "fdi_cli.design.optimal.lmi_tradeoff",
        "fdi_cli.design.optimal.hinf_hminus",
        "fdi_cli.design.optimal.unified",
    )),
    Family("robust", 8, "Enhanced robustness against model uncertainty", (
        "fdi_cli.design.robust.refmodel",
        "fdi_cli.design.robust.uncertainty_as_disturbance",
        "fdi_cli.design.robust.hminus_polytopic",
        "fdi_cli.design.robust.stochastic",
        "fdi_cli.design.robust.stochastic_mean_variance",
    )),
    Family("integrated", 12, "Integrated design of fault detection systems (FAR/FDR)", (
        "fdi_cli.design.integrated.far_fdr",
    )),
    Family("isolation", 13, "Fault isolation", (
        "fdi_cli.design.isolation.banks",
        "fdi_cli.design.isolation.structure_bank",
        "fdi_cli.design.isolation.parity_frequency",
        "fdi_cli.design.isolation.geometric",
        "fdi_cli.design.isolation.filter",
    )),
    Family("identification", 14, "Fault identification", (
        "fdi_cli.design.identification.perfect",
        "fdi_cli.design.identification.derivative",
        "fdi_cli.design.identification.optimal",
        "fdi_cli.design.identification.h2",
    )),
)


def section_number(section: str) -> tuple[int, ...]:
    """The first book section a method cites, compared numerically (the registry's book order).

    Parameters
    ----------
    section : str
        E.g. "Ding 2008, Sec. 7.9.1, Thm 7.9"; a whole chapter "Ch. 12" is its chapter number.

    Returns
    -------
    tuple of int
        (7, 9, 1), or (12,).

    Raises
    ------
    ValueError
        If no section is cited (a programming error: every method names its section).
    """
    m = re.search(r"\bSecs?\.\s*(\d+(?:\.\d+)*)", section) or re.search(r"\bCh\.\s*(\d+)", section)
    if m is None:
        raise ValueError(f"no book section in {section!r}")  # programming error: every method names its section
    return tuple(int(x) for x in m.group(1).split("."))


#: the start of a method's ``invariance`` text when its default design does not depend on how the plant is written
WRITING_FREE = ("the same residual, up to an orthogonal factor (one per residual group), with the state in other "
                "coordinates (x = T z) or the outputs in other units (y → S y), measured")


@dataclass(frozen=True)
class Method:
    name: str
    section: str  # "Ding 2008, Sec. 5.4"
    summary: str
    options: object  # fdi_cli.spec.schema.Map
    conditions: str  # human-readable applicability conditions
    applies: Callable  # (plant) -> None if applicable, else the failed condition (str)
    design: Callable  # (plant, options: dict) -> DesignResult
    priority: int = 0  # larger is preferred when the spec names no method and has no simulation to assess
    uses_uncertainty: bool = False  # designs for the declared model uncertainty (Ch. 8)
    aliases: tuple[str, ...] = ()  # former names, still accepted in specs and on the command line
    needs_options: tuple[str, ...] = ()  # options without a default the design cannot do without (besides required keys)
    needs: Callable | None = None  # (plant, options: dict) -> None, or a failed condition that depends on the options
    #: how the default design depends on how the plant is written (state coordinates, output units), as measured by
    #: tests/test_user_invariance.py: which default choice makes it coordinate- and unit-free, or why the book's
    #: definition is not; "" where not stated
    invariance: str = ""
    chapter: int = 0  # set by the registry from the method's family
    family: str = ""  # set by the registry: the subpackage of fdi_cli.design
    cost: str = ""  # set by the registry (method_cost): cheap | moderate | expensive

    @property
    def section_number(self) -> tuple[int, ...]:
        return section_number(self.section)


#: the cost of designing a method, by family: Ch. 5 closed formulas and pole placement are cheap; Ch. 8 robust designs
#: (LMIs, Riccati iterations over the uncertainty) are expensive; everything else is moderate unless listed in
#: EXPENSIVE_METHODS (LMI-based designs of other chapters)
FAMILY_COST = {"observer_parity": "cheap", "robust": "expensive"}
EXPENSIVE_METHODS = ("hinf-to-hminus-lmi", "h2-to-hminus", "h2-to-h2")
COSTS = ("cheap", "moderate", "expensive")
#: chapters whose methods design a residual generator for detection: the candidates of an objective-driven default
#: design (Ch. 13 isolation banks and Ch. 14 identification filters serve other objectives and are named explicitly)
DETECTION_CHAPTERS = (5, 6, 7, 8, 12)


#: the default design's size rule (select_method): above this many plant states a candidate is not designed, with
#: the cost that rules it out (measured by bench/selection.py on its seeded random plants, one core)
_PARITY_COST = "a parity space of order s ≈ n/m: parity took 0.7 s at n = 50, over 25 s at n = 100, over 60 s at n = 200"
SIZE_LIMITS = {
    "hinf-fi": (12, "an LMI in n² unknowns: 52 s at n = 26, over 60 s and 2.6 GB at n = 50"),
    "uido-gefang": (50, "0.9 s at n = 50, over 70 s at n = 200"),
    **{name: (50, _PARITY_COST) for name in ("parity", "ui-parity", "uido-minorder", "parity-opt",
                                             "parity-order-select", "ud-approx-parity")},
}


def size_defect(method: Method, n: int) -> str | None:
    """The size rule of the default design: why ``method`` is not designed at ``n`` plant states, or None.

    Parameters
    ----------
    method : Method
        A candidate of the design selection.
    n : int
        The plant's states.

    Returns
    -------
    str or None
        "size rule: n = 200 > 12 (…the cost…)" when :data:`SIZE_LIMITS` rules it out.
    """
    limit, cost = SIZE_LIMITS.get(method.name, (None, ""))
    if limit is None or n <= limit:
        return None
    return f"size rule: n = {n} > {limit} ({cost})"


def method_cost(name: str, family: str) -> str:
    """The cost of designing a method: cheap (Ch. 5), expensive (Ch. 8 and :data:`EXPENSIVE_METHODS`), else moderate.

    Parameters
    ----------
    name : str
        The method's name.
    family : str
        Its family (subpackage of :mod:`fdi_cli.design`).

    Returns
    -------
    str
        One of :data:`COSTS`.
    """
    return "expensive" if name in EXPENSIVE_METHODS else FAMILY_COST.get(family, "moderate")


@lru_cache(maxsize=1)
def _registered() -> tuple[Method, ...]:
    out = []
    for fam in FAMILIES:
        for mod in fam.modules:
            for m in importlib.import_module(mod).METHODS:
                out.append(replace(m, chapter=fam.chapter, family=fam.name, cost=method_cost(m.name, fam.name)))
    out.sort(key=lambda m: (m.chapter, m.section_number))
    names = [n for m in out for n in (m.name, *m.aliases)]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise RuntimeError(f"design method names registered twice: {sorted(dup)}")
    return tuple(out)


def all_methods() -> list[Method]:
    """Every design method, in book order (chapter, then section number; Ding 2008, Ch. 5–14).

    Returns
    -------
    list of Method
        With ``chapter``, ``family`` and ``cost`` set.

    Examples
    --------
    >>> from fdi_cli.design.registry import all_methods
    >>> [m.name for m in all_methods()][:3]
    ['fdf', 'do', 'do-gefang']
    """
    return list(_registered())


def method_names() -> list[str]:
    """The registered method names (without aliases), in book order.

    Returns
    -------
    list of str
    """
    return [m.name for m in all_methods()]


def get_method(name: str) -> Method:
    """The method of that name or former name (alias).

    Parameters
    ----------
    name : str
        A method name or alias.

    Returns
    -------
    Method

    Raises
    ------
    KeyError
        If no method has that name.
    """
    for m in _registered():
        if name == m.name or name in m.aliases:
            return m
    raise KeyError(name)


def is_method_name(name: str) -> bool:
    """Whether ``name`` is a registered method name or alias.

    Parameters
    ----------
    name : str

    Returns
    -------
    bool
    """
    return any(name == m.name or name in m.aliases for m in _registered())


def nearest_names(name: str, n: int = 3) -> list[str]:
    """The registered names (or aliases, as their method's name) closest to ``name`` ("did you mean").

    Parameters
    ----------
    name : str
        The unknown name.
    n : int
        The most suggestions.

    Returns
    -------
    list of str
        Method names, closest first.
    """
    import difflib

    by_name = {k: m.name for m in _registered() for k in (m.name, *m.aliases)}
    out = []
    for k in difflib.get_close_matches(str(name), list(by_name), n=2 * n, cutoff=0.6):
        if by_name[k] not in out:
            out.append(by_name[k])
    return out[:n]


def unknown_method_message(name: str) -> str:
    """The message for an unknown method name: the closest names and the available ones.

    Parameters
    ----------
    name : str

    Returns
    -------
    str
    """
    close = nearest_names(name)
    hint = f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""
    return f"unknown method {name!r}{hint}; available: {', '.join(method_names())}"


def required_options(method: Method) -> list[str]:
    """The options a design of ``method`` cannot do without: the required keys of its option schema and its
    ``needs_options``.

    Parameters
    ----------
    method : Method

    Returns
    -------
    list of str
    """
    return [k for k, f in method.options.fields.items() if f.required] + list(method.needs_options)


def applicability(method: Method, plant, options: dict | None = None) -> str | None:
    """Whether ``method`` applies to ``plant`` with ``options`` (None: its defaults): None, or the failed condition.

    The method's own conditions come first (``method.applies``: dimensions, ranks, time domain, declared spec
    sections), then those that depend on the options (``method.needs``, e.g. the faults an isolation filter
    selects, a covariance given as an option instead of in the spec), in the order the design checks them, then an
    option without a default that the design needs (a default design cannot supply it).

    Parameters
    ----------
    method : Method
    plant : Plant
    options : dict, optional
        The options the design would get.

    Returns
    -------
    str or None
    """
    options = options or {}
    why = method.applies(plant)
    if why is None and method.needs is not None:
        why = method.needs(plant, options)
    missing = [k for k in required_options(method) if options.get(k) is None]
    if why is None and missing:
        why = f"needs option {', '.join(missing)} (no default)"
    return why


def applicability_rows(plant) -> list[dict]:
    """``fdi methods SPEC``: per method (book order) ``name``, ``chapter``, ``cost``, ``applies`` and ``reason`` (the
    failed condition of :func:`applicability` with the default options, None when it applies).

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    list of dict
    """
    rows = []
    for m in all_methods():
        why = applicability(m, plant)
        rows.append({"name": m.name, "chapter": m.chapter, "cost": m.cost, "applies": why is None, "reason": why})
    return rows


def applicable_methods(plant) -> list[Method]:
    """The methods whose applicability conditions hold for ``plant`` with their default options, in book order.

    Parameters
    ----------
    plant : Plant
        The plant (:class:`fdi_cli.model.plant.Plant`).

    Returns
    -------
    list of Method
    """
    return [m for m in all_methods() if applicability(m, plant) is None]


def candidate_methods(plant, include_expensive: bool = False) -> list[Method]:
    """The applicable detection methods (chapters :data:`DETECTION_CHAPTERS`) of an objective-driven default
    design, in book order.

    Parameters
    ----------
    plant : Plant
        The plant.
    include_expensive : bool
        Also the expensive ones (``--all-methods``).

    Returns
    -------
    list of Method
    """
    return [m for m in applicable_methods(plant) if m.chapter in DETECTION_CHAPTERS
            and (include_expensive or m.cost != "expensive")]


def choose_method(plant) -> Method:
    """The best applicable method for a spec that names none and has no simulation section to assess
    candidates on: highest priority, among equals the first in book order.

    Parameters
    ----------
    plant : Plant
        The plant.

    Returns
    -------
    Method

    Raises
    ------
    MethodNotApplicable
        If no registered method applies (every method's failed condition is listed).
    """
    for m in sorted(all_methods(), key=lambda m: -m.priority):  # stable: book order among equals
        if applicability(m, plant) is None:
            return m  # the later ones need not be tested
    reasons = "; ".join(f"{m.name}: {applicability(m, plant)}" for m in all_methods())
    raise MethodNotApplicable("auto", f"no registered method applies ({reasons})")


def check_applies(method: Method, plant, options: dict | None = None) -> None:
    """Refuse a method whose applicability condition fails for ``plant`` with ``options``
    (:func:`applicability`).

    Parameters
    ----------
    method : Method
        A registered method.
    plant : Plant
        The plant.
    options : dict, optional
        The design's validated options (None: the defaults).

    Raises
    ------
    MethodNotApplicable
        Naming the failed condition and the methods that apply (exit code 3).
    """
    reason = applicability(method, plant, options)
    if reason is not None:
        others = [m.name for m in applicable_methods(plant) if m.name != method.name]
        raise MethodNotApplicable(method.name, reason, others)
