"""A small declarative schema: one description serves validation and JSON Schema export.

Each node type checks a value parsed from YAML, returns the normalised Python value (numpy arrays for
matrices, floats for numbers given as numeric strings) and raises :class:`SpecError` with the YAML path
and line. ``json_schema()`` gives the equivalent JSON Schema fragment (``fdi schema``).

Limit: every number in a spec is finite and at most :data:`MAX_MAGNITUDE` in magnitude, so that
products of a few entries (A², symmetrised covariances, Gramians) cannot overflow; rescale the units
of a model whose entries are larger.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from fdi_cli.errors import SpecError
from fdi_cli.spec.yamlio import PathKey, format_path

MAX_MAGNITUDE = 1e150  #: largest |number| accepted anywhere in a spec (and in its expressions)


@dataclass
class Context:
    """Where a value came from: the file name and the YAML path → line map."""

    file: str | None = None
    lines: dict = field(default_factory=dict)

    def error(self, path: PathKey, message: str) -> SpecError:
        line = None
        for k in range(len(path), -1, -1):  # nearest ancestor that has a line
            line = self.lines.get(tuple(path[:k]))
            if line is not None:
                break
        return SpecError(format_path(path), message, line=line, file=self.file)


def _describe(value) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"the boolean {value}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return f"{value!r}"


def to_float(value, path: PathKey, ctx: Context) -> float:
    """A finite real number of magnitude at most :data:`MAX_MAGNITUDE`; numeric strings such as
    ``"1e-3"`` (how PyYAML reads them) are accepted."""
    if isinstance(value, bool) or value is None:
        raise ctx.error(path, f"expected a number, got {_describe(value)}")
    if isinstance(value, int | float):
        x = float(value) if isinstance(value, float) or abs(value) <= MAX_MAGNITUDE else MAX_MAGNITUDE * 10
    elif isinstance(value, str):
        try:
            x = float(value.strip())
        except ValueError:
            raise ctx.error(path, f"expected a number, got the text {_short(value)}") from None
    else:
        raise ctx.error(path, f"expected a number, got {_describe(value)}")
    if not math.isfinite(x):
        raise ctx.error(path, f"expected a finite number, got {_short(value)}")
    if abs(x) > MAX_MAGNITUDE:
        raise ctx.error(path, f"expected a number of magnitude at most {MAX_MAGNITUDE:g}, got {_short(value)} "
                        "(rescale the units of the model)")
    return x


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:36] + " ..."


class Node:
    doc: str = ""

    def validate(self, value, path: PathKey, ctx: Context):  # pragma: no cover - interface
        raise NotImplementedError

    def json_schema(self) -> dict:  # pragma: no cover - interface
        raise NotImplementedError

    def _with_doc(self, d: dict) -> dict:
        if self.doc:
            d["description"] = self.doc
        return d


class Num(Node):
    """A number; ``limit_note`` (why the maximum, how to go past it) is added to its message."""

    def __init__(self, doc="", minimum=None, exclusive_minimum=None, maximum=None, integer=False, limit_note=""):
        self.doc, self.minimum, self.exclusive_minimum = doc, minimum, exclusive_minimum
        self.maximum, self.integer, self.limit_note = maximum, integer, limit_note

    def validate(self, value, path, ctx):
        x = to_float(value, path, ctx)
        if self.integer and x != int(x):
            raise ctx.error(path, f"expected a whole number, got {value!r}")
        if self.minimum is not None and x < self.minimum:
            raise ctx.error(path, f"expected a number >= {self.minimum}, got {value!r}")
        if self.exclusive_minimum is not None and x <= self.exclusive_minimum:
            raise ctx.error(path, f"expected a number > {self.exclusive_minimum}, got {value!r}")
        if self.maximum is not None and x > self.maximum:
            note = f" ({self.limit_note})" if self.limit_note else ""
            raise ctx.error(path, f"expected a number <= {self.maximum}, got {_short(value)}{note}")
        return int(x) if self.integer else x

    def json_schema(self):
        num = {"type": "integer" if self.integer else "number"}
        for key, val in (("minimum", self.minimum), ("exclusiveMinimum", self.exclusive_minimum),
                         ("maximum", self.maximum)):
            if val is not None:
                num[key] = val
        return self._with_doc({"anyOf": [num, {"type": "string", "pattern": _NUM_PATTERN}]})


_NUM_PATTERN = r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$"


class Str(Node):
    """Text, optionally one of ``enum``: a list, or a function returning it, called when the schema is used (so
    that a registry can supply the names without being imported when the schema is built)."""

    def __init__(self, doc="", enum=None, pattern=None):
        self.doc, self._enum, self.pattern = doc, enum, pattern

    @property
    def enum(self):
        return list(self._enum()) if callable(self._enum) else self._enum

    def validate(self, value, path, ctx):
        if not isinstance(value, str):
            raise ctx.error(path, f"expected text, got {_describe(value)}")
        if self.enum is not None and value not in self.enum:
            raise ctx.error(path, f"expected one of {', '.join(self.enum)}; got {value!r}")
        if self.pattern is not None and not re.fullmatch(self.pattern, value):
            raise ctx.error(path, f"expected a name matching {self.pattern}, got {value!r}")
        return value

    def json_schema(self):
        d = {"type": "string"}
        if self.enum is not None:
            d["enum"] = list(self.enum)
        if self.pattern is not None:
            d["pattern"] = f"^{self.pattern}$"
        return self._with_doc(d)


NAME = r"[A-Za-z_][A-Za-z0-9_.\-]*"


def Name(doc=""):
    return Str(doc, pattern=NAME)


class Bool(Node):
    def __init__(self, doc=""):
        self.doc = doc

    def validate(self, value, path, ctx):
        if not isinstance(value, bool):
            raise ctx.error(path, f"expected true or false, got {_describe(value)}")
        return value

    def json_schema(self):
        return self._with_doc({"type": "boolean"})


class Matrix(Node):
    """A real matrix as row-major nested lists. A flat list is one column; a number is 1×1."""

    def __init__(self, doc="", square=False):
        self.doc, self.square = doc, square

    def validate(self, value, path, ctx):
        import numpy as np

        if isinstance(value, list) and not value:
            raise ctx.error(path, "expected a matrix (nested lists of numbers), got an empty list")
        if isinstance(value, list) and all(not isinstance(v, list) for v in value):
            rows = [[to_float(v, path + (i,), ctx)] for i, v in enumerate(value)]
        elif isinstance(value, list):
            rows = []
            for i, row in enumerate(value):
                if not isinstance(row, list) or not row:
                    raise ctx.error(path + (i,), f"expected a non-empty row of numbers, got {_describe(row)}")
                rows.append([to_float(v, path + (i, j), ctx) for j, v in enumerate(row)])
            widths = {len(r) for r in rows}
            if len(widths) != 1:
                raise ctx.error(path, f"rows have different lengths {sorted(widths)}; expected a rectangular matrix")
        elif isinstance(value, int | float | str) and not isinstance(value, bool):
            rows = [[to_float(value, path, ctx)]]
        else:
            raise ctx.error(path, f"expected a matrix (nested lists of numbers), got {_describe(value)}")
        M = np.array(rows, dtype=float)
        if self.square and M.shape[0] != M.shape[1]:
            raise ctx.error(path, f"expected a square matrix, got {M.shape[0]}x{M.shape[1]}")
        return M

    def json_schema(self):
        num = Num().json_schema()
        return self._with_doc({"anyOf": [
            {"type": "array", "minItems": 1, "items": {"type": "array", "minItems": 1, "items": num}},
            {"type": "array", "minItems": 1, "items": num}, num]})


class Vector(Node):
    """A list of numbers (a single number is a list of one)."""

    def __init__(self, doc="", min_len=1):
        self.doc, self.min_len = doc, min_len

    def validate(self, value, path, ctx):
        import numpy as np

        if not isinstance(value, list):
            value = [value]
        if len(value) < self.min_len:
            raise ctx.error(path, f"expected a list of at least {self.min_len} numbers, got {_describe(value)}")
        return np.array([to_float(v, path + (i,), ctx) for i, v in enumerate(value)], dtype=float)

    def json_schema(self):
        num = Num().json_schema()
        return self._with_doc({"anyOf": [{"type": "array", "minItems": self.min_len, "items": num}, num]})


class List(Node):
    """A list of items; ``max_len`` (with ``limit_note``: why, and how to go past it) bounds its length."""

    def __init__(self, item: Node, doc="", min_len=1, unique_names=False, max_len=None, limit_note=""):
        self.item, self.doc, self.min_len, self.unique_names = item, doc, min_len, unique_names
        self.max_len, self.limit_note = max_len, limit_note

    def validate(self, value, path, ctx):
        if not isinstance(value, list):
            raise ctx.error(path, f"expected a list, got {_describe(value)}")
        if len(value) < self.min_len:
            raise ctx.error(path, f"expected a list of at least {self.min_len} entries, got "
                                  f"{'an empty list' if not value else f'{len(value)}'}")
        if self.max_len is not None and len(value) > self.max_len:
            note = f" ({self.limit_note})" if self.limit_note else ""
            raise ctx.error(path, f"expected at most {self.max_len} entries, got {len(value)}{note}")
        out = [self.item.validate(v, path + (i,), ctx) for i, v in enumerate(value)]
        if self.unique_names:
            seen = {}
            for i, v in enumerate(out):
                key = v["name"] if isinstance(v, dict) else v
                if key in seen:
                    raise ctx.error(path + (i,), f"duplicate name {key!r} (also at index {seen[key]})")
                seen[key] = i
        return out

    def json_schema(self):
        d = {"type": "array", "minItems": self.min_len, "items": self.item.json_schema()}
        if self.max_len is not None:
            d["maxItems"] = self.max_len
        return self._with_doc(d)


@dataclass
class F:
    """A field of a :class:`Map`."""

    node: Node
    required: bool = False
    default: object = None


class Map(Node):
    """A mapping with known keys; unknown keys are errors (typos must not pass silently)."""

    def __init__(self, fields: dict[str, F], doc="", exclusive: list[tuple[str, ...]] | None = None):
        self.fields, self.doc, self.exclusive = fields, doc, exclusive or []

    def validate(self, value, path, ctx):
        if not isinstance(value, dict):
            raise ctx.error(path, f"expected a mapping with keys {', '.join(self.fields)}; got {_describe(value)}")
        for key in value:
            if key not in self.fields:
                close = _closest(key, self.fields)
                hint = f" (did you mean {close!r}?)" if close else ""
                raise ctx.error(path + (key,), f"unknown key{hint}; allowed keys: {', '.join(self.fields)}")
        for group in self.exclusive:
            present = [k for k in group if k in value]
            if len(present) > 1:
                raise ctx.error(path, f"give only one of {', '.join(group)}; got {', '.join(present)}")
        out = {}
        for key, f in self.fields.items():
            if key in value and value[key] is not None:
                out[key] = f.node.validate(value[key], path + (key,), ctx)
            elif f.required:
                raise ctx.error(path + (key,), f"missing required key '{key}'"
                                + (f" ({f.node.doc})" if f.node.doc else ""))
            else:
                out[key] = f.default
        return out

    def json_schema(self):
        props = {k: f.node.json_schema() for k, f in self.fields.items()}
        d = {"type": "object", "properties": props, "additionalProperties": False}
        req = [k for k, f in self.fields.items() if f.required]
        if req:
            d["required"] = req
        return self._with_doc(d)


class Dict(Node):
    """A mapping with free keys (names) and values of one kind (e.g. parameters)."""

    def __init__(self, value: Node, doc=""):
        self.value, self.doc = value, doc

    def validate(self, value, path, ctx):
        if not isinstance(value, dict):
            raise ctx.error(path, f"expected a mapping, got {_describe(value)}")
        out = {}
        for k, v in value.items():
            if not re.fullmatch(NAME, k):
                raise ctx.error(path + (k,), f"expected a name matching {NAME}, got {k!r}")
            out[k] = self.value.validate(v, path + (k,), ctx)
        return out

    def json_schema(self):
        return self._with_doc({"type": "object", "additionalProperties": self.value.json_schema()})


class AnyOf(Node):
    """The first alternative that accepts the value wins; the error lists what was expected."""

    def __init__(self, *alts: Node, doc="", expected=""):
        self.alts, self.doc, self.expected = alts, doc, expected

    def validate(self, value, path, ctx):
        errors = []
        for alt in self.alts:
            try:
                return alt.validate(value, path, ctx)
            except SpecError as exc:
                errors.append(exc)
        # the error from the deepest path is the most informative
        best = max(errors, key=lambda e: len(e.path))
        if self.expected and best.path == format_path(path):
            raise ctx.error(path, f"expected {self.expected}; got {_describe(value)}")
        raise best

    def json_schema(self):
        return self._with_doc({"anyOf": [a.json_schema() for a in self.alts]})


def _closest(key: str, options) -> str | None:
    import difflib

    m = difflib.get_close_matches(key, list(options), n=1, cutoff=0.6)
    return m[0] if m else None


class AnyValue(Node):
    """Any YAML value, passed through unchecked (checked later by its consumer, e.g. a method)."""

    def __init__(self, doc=""):
        self.doc = doc

    def validate(self, value, path, ctx):
        return value

    def json_schema(self):
        return self._with_doc({})


class Poles(Node):
    """A list of poles: numbers, or texts like ``"-1+2j"`` for complex ones (conjugates must pair)."""

    def __init__(self, doc=""):
        self.doc = doc

    def validate(self, value, path, ctx):
        import numpy as np

        if not isinstance(value, list):
            value = [value]
        if not value:
            raise ctx.error(path, "expected a list of poles, got an empty list")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, str):
                try:
                    z = complex(v.replace(" ", "").replace("i", "j"))
                except ValueError:
                    raise ctx.error(path + (i,), f"expected a pole (number or text like '-1+2j'), got {v!r}") from None
            else:
                z = complex(to_float(v, path + (i,), ctx))
            if not (math.isfinite(z.real) and math.isfinite(z.imag)):
                raise ctx.error(path + (i,), f"expected a finite pole, got {_short(v)}")
            if abs(z) > MAX_MAGNITUDE:
                raise ctx.error(path + (i,), f"expected a pole of magnitude at most {MAX_MAGNITUDE:g}, got {_short(v)}")
            out.append(z)
        arr = np.array(out)
        cplx = arr[np.abs(arr.imag) > 0]
        if sorted(np.round(cplx, 12).tolist(), key=lambda z: (z.real, z.imag)) != sorted(
                np.round(cplx.conj(), 12).tolist(), key=lambda z: (z.real, z.imag)):
            raise ctx.error(path, "complex poles must come in conjugate pairs")
        return arr

    def json_schema(self):
        num = Num().json_schema()
        return self._with_doc({"type": "array", "items": {"anyOf": [num, {"type": "string"}]}})
