"""Validation of method options, with YAML paths (``design.options.poles``) or, for options given on
the command line, the override (``-o poles``).

Limits for every method at once, by option name (:data:`OPTION_LIMITS`): a parity order (``order``,
``s_start``, ``s_max``, ``max_order``) is at most :data:`MAX_PARITY_ORDER`, a frequency grid
(``points``) has at most :data:`MAX_GRID_POINTS` points, a randomised threshold draws at most
:data:`~fdi_cli.spec.limits.MAX_RUNS` ``samples``.

Options that can be checked only while designing (the number of poles against the observer order,
the shape of a given gain ``L``) are refused by the method with :func:`option_error`: a
:class:`~fdi_cli.errors.SpecError` (exit 2) that names the spec line and YAML path of the option, or
the ``-o`` override it came from.
"""

from __future__ import annotations

import re

import numpy as np

from fdi_cli.errors import SpecError
from fdi_cli.spec.limits import MAX_RUNS
from fdi_cli.spec.schema import Context, Map
from fdi_cli.spec.yamlio import format_path

MAX_PARITY_ORDER = 200  #: parity orders s: the stacked matrices have (s + 1) m rows
MAX_GRID_POINTS = 100_000  #: frequency-grid points

OPTION_LIMITS = {
    "order": (MAX_PARITY_ORDER, "the largest parity order"),
    "s_start": (MAX_PARITY_ORDER, "the largest parity order"),
    "s_max": (MAX_PARITY_ORDER, "the largest parity order"),
    "max_order": (MAX_PARITY_ORDER, "the largest parity order"),
    "points": (MAX_GRID_POINTS, "the most frequency-grid points"),
    "samples": (MAX_RUNS, "the most random samples"),
}


class Options(dict):
    """Validated options that remember where they came from (see :func:`option_error`)."""

    key: tuple = ()
    ctx: Context | None = None
    overrides: frozenset = frozenset()


def validate_options(schema: Map, options: dict, path: str, ctx: Context | None,
                     overrides: dict | None = None) -> Options:
    """Validate ``options`` (the spec's, updated with the command-line ``overrides``) against ``schema``."""
    ctx = ctx or Context()
    key = tuple(int(p) if p.isdigit() else p for p in path.split(".")) + ("options",)
    given = frozenset(overrides or ())
    try:
        out = Options(schema.validate(options or {}, key, ctx))
        for name, (limit, what) in OPTION_LIMITS.items():
            v = out.get(name)
            if isinstance(v, int) and not isinstance(v, bool) and v > limit:
                raise ctx.error(key + (name,), f"expected at most {limit} ({what} accepted), got {v}")
    except SpecError as exc:
        rest = exc.path[len(format_path(key)):].lstrip(".")
        name = re.match(r"[^.\[]*", rest).group()
        if name and name in given:
            raise SpecError(f"-o {rest}", exc.message) from None
        if not name and given:  # the mapping as a whole, e.g. -o L beside the spec's poles: name both sides
            where = f"{exc.file or 'spec'}" + (f":{exc.line}" if exc.line is not None else "")
            raise SpecError(f"-o {', '.join(sorted(given))}", f"{exc.message} (-o adds to the spec's {exc.path}, "
                            f"{where}: remove the other key there)") from None
        raise
    out.key, out.ctx, out.overrides = key, ctx, given
    return out


def expect_count(opts: dict, name: str, expected: int, what: str) -> None:
    """Refuse (exit 2, at the option's spec line or ``-o``) an option ``name`` given with other than ``expected``
    values, e.g. poles for a block of known order, before the numerics see it."""
    value = opts.get(name)
    if value is not None and np.size(value) != expected:
        raise option_error(opts, name, f"expected {expected} values ({what}), got {np.size(value)}")


def option_error(opts: dict, name: str, message: str) -> SpecError:
    """The error for option ``name`` found while designing: at its spec line and YAML path, or at its
    ``-o`` override (plain dicts, e.g. from a test, give the path ``options.<name>``)."""
    if not isinstance(opts, Options):
        return SpecError(f"options.{name}", message)
    if name in opts.overrides:
        return SpecError(f"-o {name}", message)
    return opts.ctx.error(opts.key + (name,), message)
