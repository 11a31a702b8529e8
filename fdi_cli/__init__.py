"""fdi — a command-line design workbench for model-based fault detection, isolation and
identification, after S.X. Ding, *Model-based Fault Diagnosis Techniques* (Springer 2008).

The Python API is :mod:`fdi_cli.api`: ``import fdi_cli.api as fdi; fdi.design("dc_motor")``.
``fdi_cli.design`` is the package of the design methods (one subpackage per chapter of the book), not
the API function :func:`fdi_cli.api.design`. The API's other names are also available here as
``fdi_cli.<name>``, loaded on first use (PEP 562) so that ``import fdi_cli`` and ``fdi --help`` import
no heavy library.
"""

import importlib

__version__ = "0.1.0"

#: names of :mod:`fdi_cli.api` available as ``fdi_cli.<name>`` (``design`` is the package of the methods)
API = ("load_spec", "check", "export", "generate_code", "plant_from_control", "to_control", "DesignResult",
       "Generator")

__all__ = ["__version__", *API]


def __getattr__(name):
    if name in API:
        # resolved at attribute access, not at import: the package itself stays at the base layer
        return getattr(importlib.import_module(f"{__name__}.api"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *API])
