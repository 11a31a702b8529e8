"""Docstrings of the public API, in the style of python-control's ``docstrings_test.py``.

Every public function of :data:`MODULES` (defined there, name without a leading underscore, listed in the
module's ``__all__`` if it has one) has a numpydoc docstring (parsed with :mod:`numpydoc.docscrape`) whose
Parameters section names exactly the parameters of its signature (``*args`` / ``**kwargs`` as such) and
a Returns section unless it returns None. The ``>>>`` examples of these modules run as doctests; every
entry point of :mod:`fdi_cli.api` has one. (Whether a docstring cites the right book section is left to
review.)
"""

from __future__ import annotations

import doctest
import importlib
import inspect

import pytest
from numpydoc.docscrape import FunctionDoc

MODULES = ("fdi_cli.api", "fdi_cli.numerics.norms", "fdi_cli.numerics.stability", "fdi_cli.numerics.factorization",
           "fdi_cli.numerics.nullspace", "fdi_cli.numerics.placement", "fdi_cli.numerics.bounded_minimum",
           "fdi_cli.model.plant", "fdi_cli.design.registry")
#: entry points of fdi_cli.api that carry a runnable example
EXAMPLES = ("load_spec", "design", "check", "export", "generate_code", "plant_from_control", "to_control")


def _public_functions():
    out = []
    for name in MODULES:
        mod = importlib.import_module(name)
        listed = getattr(mod, "__all__", None)
        for attr, obj in vars(mod).items():
            if attr.startswith("_") or not inspect.isfunction(obj) or obj.__module__ != name:
                continue
            if listed is not None and attr not in listed:
                continue
            out.append(pytest.param(obj, id=f"{name}.{attr}"))
    return out


def _signature_names(fn) -> list[str]:
    names = []
    for p in inspect.signature(fn).parameters.values():
        prefix = {p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "")
        names.append(prefix + p.name)
    return names


def _documented_names(doc: FunctionDoc) -> list[str]:
    return [n.strip() for p in doc["Parameters"] for n in p.name.split(",") if n.strip()]


@pytest.mark.parametrize("fn", _public_functions())
def test_parameters_match_the_signature(fn):
    assert fn.__doc__, f"{fn.__qualname__}: no docstring"
    doc = FunctionDoc(fn)
    sig, documented = _signature_names(fn), _documented_names(doc)
    assert sig == documented, (f"{fn.__module__}.{fn.__qualname__}: signature {sig}, documented {documented}")
    ret = inspect.signature(fn).return_annotation
    if ret not in (None, "None"):
        assert doc["Returns"] or doc["Yields"], f"{fn.__module__}.{fn.__qualname__}: no Returns section"


@pytest.mark.parametrize("name", EXAMPLES)
def test_api_entry_points_have_an_example(name):
    import fdi_cli.api as api

    doc = FunctionDoc(getattr(api, name))
    assert any(">>>" in line for line in doc["Examples"]), f"fdi_cli.api.{name}: no runnable example"


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name):
    """The ``>>>`` examples of the module's docstrings run as doctests (those of fdi_cli.api design a benchmark)."""
    mod = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(mod, name) if t.examples]
    if name == "fdi_cli.api":
        assert {t.name.rpartition(".")[2] for t in tests} >= set(EXAMPLES)
    for t in tests:
        runner.run(t)
    res = runner.summarize(verbose=False)
    assert res.failed == 0, f"{res.failed} of {res.attempted} examples of {name} failed (see the output above)"
