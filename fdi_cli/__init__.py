"""fdi — a command-line design workbench for model-based fault detection, isolation and
identification, after S.X. Ding, *Model-based Fault Diagnosis Techniques* (Springer 2008).

The Python API (:mod:`fdi_cli.api`) is exported lazily (PEP 562), so that ``fdi --help`` imports no
heavy library: ``import fdi_cli as fdi; fdi.design("dc_motor")``. ``fdi_cli.design`` is also the
package of the design methods: the attribute is a callable that runs :func:`fdi_cli.api.design` and
resolves attributes (``fdi_cli.design.registry``) in that package, so both uses keep working.
"""

import functools
import importlib
import sys
import types

__version__ = "0.1.0"

#: names of :mod:`fdi_cli.api` available as ``fdi_cli.<name>``
API = ("load_spec", "design", "check", "export", "generate_code", "plant_from_control", "to_control",
       "DesignResult", "Generator")

__all__ = ["__version__", *API]


class _DesignEntry:
    """``fdi_cli.design``: calling it is :func:`fdi_cli.api.design`; its attributes are those of the
    ``fdi_cli.design`` package (the import system and ``import fdi_cli.design.x as y`` look them up)."""

    def __init__(self):
        functools.update_wrapper(self, importlib.import_module(f"{__name__}.api").design)

    def __call__(self, *args, **kwargs):
        return self.__wrapped__(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(importlib.import_module(f"{__name__}.design"), name)

    def __repr__(self):
        return "<fdi_cli.design: the API function fdi_cli.api.design and the package of the design methods>"


class _Package(types.ModuleType):
    """The package module: ``design`` is the :class:`_DesignEntry`; setting it (the import system does so
    when the ``fdi_cli.design`` package is imported) leaves the entry in place."""

    @property
    def design(self):
        return _DesignEntry()

    @design.setter
    def design(self, module):
        pass  # the package stays in sys.modules["fdi_cli.design"]; the entry resolves attributes there


sys.modules[__name__].__class__ = _Package


def __getattr__(name):
    if name in API:
        # resolved at attribute access, not at import: the package itself stays at the base layer
        return getattr(importlib.import_module(f"{__name__}.api"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *API])
