"""Read a YAML spec file safely and remember the line of every node.

``yaml.safe_load`` alone loses positions, so the file is composed once into a node tree and turned
into plain Python data while a map from YAML path (a tuple of keys and indices) to the 1-based line
is filled in. Errors name the file and line, never show a traceback.
"""

from __future__ import annotations

from pathlib import Path

from fdi_cli.errors import SpecError

PathKey = tuple  # ("plant", "A", 0, 2)


def format_path(path: PathKey) -> str:
    """``("plant", "A", 0, 2)`` → ``plant.A[0][2]``."""
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


def read_spec_file(path: str | Path) -> tuple[object, dict[PathKey, int]]:
    """Return ``(data, lines)`` for a YAML file; raise :class:`SpecError` for anything unreadable."""
    import yaml

    p = Path(path)
    fname = str(path)
    if p.is_dir():
        raise SpecError("", "is a directory, expected a YAML spec file", file=fname)
    if not p.exists():
        raise SpecError("", "no such file", file=fname)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError("", f"cannot read the file ({exc.__class__.__name__}: {exc})", file=fname) from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise SpecError("", f"YAML syntax error: {problem}", line=line, file=fname) from None
    if node is None:
        raise SpecError("", "the file is empty, expected a mapping with 'fdi', 'name' and 'plant'", file=fname)
    lines: dict[PathKey, int] = {}
    constructor = yaml.SafeLoader(text)
    try:
        data = _to_python(node, (), lines, constructor, fname)
    finally:
        constructor.dispose()
    return data, lines


def _to_python(node, path, lines, constructor, fname):
    import yaml

    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise SpecError(format_path(path), "mapping keys must be plain names",
                                line=key_node.start_mark.line + 1, file=fname)
            key = constructor.construct_object(key_node)
            if not isinstance(key, str):
                key = str(key)
            if key in out:
                raise SpecError(format_path(path + (key,)), "duplicate key",
                                line=key_node.start_mark.line + 1, file=fname)
            out[key] = _to_python(value_node, path + (key,), lines, constructor, fname)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_to_python(v, path + (i,), lines, constructor, fname) for i, v in enumerate(node.value)]
    try:
        return constructor.construct_object(node, deep=True)
    except yaml.YAMLError as exc:
        raise SpecError(format_path(path), f"cannot read value: {exc}", line=lines[path], file=fname) from None
