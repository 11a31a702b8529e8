"""JSON text with two-space indentation, byte for byte as ``json.dumps(obj, indent=2)`` writes it, but fast on
large numeric arrays.

``json.dumps`` with ``indent`` runs its pure-Python encoder for every value; an exported generator of order 200
holds some 10⁵ numbers (0.8 s). Here a list of plain numbers (the rows of a matrix) is encoded by the C encoder
in one call and laid out on indented lines; everything else follows the standard encoder's rules (same key
order, separators ``", "`` / ``": "``, ASCII escapes, ``NaN``/``Infinity`` unless ``allow_nan`` is false).
"""

from __future__ import annotations

import json

_NUMBER = (int, float)


def _numbers(v: list) -> bool:
    return all(type(x) in _NUMBER for x in v)


def _key(k, allow_nan: bool) -> str:
    """A dict key as the standard encoder turns it into a string."""
    if isinstance(k, str):
        return k
    if k is True or k is False or k is None:
        return json.dumps(k)
    if isinstance(k, _NUMBER):
        return json.dumps(k, allow_nan=allow_nan)
    raise TypeError(f"keys must be str, int, float, bool or None, not {type(k).__name__}")


def _encode(v, level: int, allow_nan: bool, out: list) -> None:
    if isinstance(v, dict):
        if not v:
            out.append("{}")
            return
        inner = "\n" + "  " * (level + 1)
        out.append("{")
        first = True
        for k, w in v.items():
            out.append(inner if first else "," + inner)
            first = False
            out.append(json.dumps(_key(k, allow_nan)) + ": ")
            _encode(w, level + 1, allow_nan, out)
        out.append("\n" + "  " * level + "}")
    elif isinstance(v, list | tuple):
        if not v:
            out.append("[]")
            return
        inner = "\n" + "  " * (level + 1)
        if _numbers(v):  # one C-encoder call; a number's text never holds ", "
            out.append("[" + inner + json.dumps(list(v), allow_nan=allow_nan)[1:-1].replace(", ", "," + inner)
                       + "\n" + "  " * level + "]")
            return
        out.append("[")
        for i, w in enumerate(v):
            out.append(inner if i == 0 else "," + inner)
            _encode(w, level + 1, allow_nan, out)
        out.append("\n" + "  " * level + "]")
    else:
        out.append(json.dumps(v, allow_nan=allow_nan))


def dumps(obj, allow_nan: bool = True) -> str:
    """``json.dumps(obj, indent=2, allow_nan=allow_nan)``, the same text.

    Parameters
    ----------
    obj : JSON-serialisable object
        Dicts, lists, tuples, strings, numbers, booleans and None.
    allow_nan : bool
        As for :func:`json.dumps`: False raises ValueError for NaN and ±∞.

    Returns
    -------
    str
    """
    out: list = []
    _encode(obj, 0, allow_nan, out)
    return "".join(out)
