"""Read a YAML spec file safely, within stated bounds, and remember the line of every node.

The file is read as bytes (at most :data:`MAX_FILE_BYTES`; regular files larger than that are refused
before reading, and pipes or devices such as ``/dev/zero`` are read only up to the limit), decoded as
UTF-8 and turned into plain Python data directly from the parser's event stream, with no recursion
and no PyYAML constructor beyond the core scalars. Every refusal is a :class:`SpecError` naming the
file, the line and the YAML path.

What is accepted is the YAML core schema:

* Tags: only ``!!str``, ``!!int``, ``!!float``, ``!!bool``, ``!!null`` on scalars, ``!!seq`` on
  sequences and ``!!map`` on mappings (and the non-specific ``!``). Any other tag — on a scalar, a
  sequence, a mapping or a key, e.g. ``!!python/object:os.system`` — is refused. An explicitly tagged
  scalar must be readable as its tag (``!!float abc`` is refused). Dates are read as text.
* Mapping keys are plain scalars (not collections, not aliases); YAML merge keys (``<<``) are refused.
* Anchors and aliases: at most :data:`MAX_ALIASES` alias uses, and at most :data:`MAX_NODES` values
  in the document with every alias expanded (an alias counts the size of what it stands for, so
  "billion laughs" documents are refused after a few steps); an alias inside the collection it
  names (a recursive alias) is refused.
* Collections nest at most :data:`MAX_DEPTH` levels.

Lines are kept compactly: a path's line is stored only where it differs from its parent's, and
:meth:`fdi_cli.spec.schema.Context.error` looks up the nearest ancestor, which gives the same answer
as a full map (a 1000 x 1000 matrix in flow style stores 1000 row lines, not a million entries).
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

from fdi_cli.errors import SpecError

PathKey = tuple  # ("plant", "A", 0, 2)

MAX_FILE_BYTES = 10 * 1024 * 1024  #: largest spec file read (10 MB)
MAX_DEPTH = 64  #: deepest nesting of sequences and mappings
MAX_ALIASES = 1000  #: most alias uses (``*name``) in one document
MAX_NODES = 2_000_000  #: most values (scalars and collections) with every alias expanded

_CORE = "tag:yaml.org,2002:"
_SCALAR_TAGS = {_CORE + t for t in ("str", "int", "float", "bool", "null")}
_COLLECTION_TAG = {"sequence": _CORE + "seq", "mapping": _CORE + "map"}
_IMPLICIT_AS_TEXT = {_CORE + t for t in ("timestamp", "value", "str")}
_NULLS = {"", "~", "null", "Null", "NULL"}
# plain decimals that the YAML 1.1 resolver reads as int / float, read without it (matrices are large)
_PLAIN_INT = re.compile(r"[-+]?(?:0|[1-9][0-9]*)")
_PLAIN_FLOAT = re.compile(r"[-+]?[0-9]+\.[0-9]*(?:[eE][-+][0-9]+)?")
_INT_DIGITS = 4300  # Python's own limit for reading an int from text (longer ones are refused)


def format_path(path: PathKey) -> str:
    """``("plant", "A", 0, 2)`` → ``plant.A[0][2]``."""
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


def parse_path(text: str) -> PathKey:
    """``plant.A[0][2]`` → ``("plant", "A", 0, 2)`` (the inverse of :func:`format_path`)."""
    return tuple(int(idx) if idx else name for name, idx in re.findall(r"([^.\[\]]+)|\[(\d+)\]", text))


def _show_tag(tag: str) -> str:
    return "!!" + tag[len(_CORE):] if tag.startswith(_CORE) else tag


def read_bounded(path: str | Path, what: str) -> bytes:
    """The bytes of ``path``, refusing more than :data:`MAX_FILE_BYTES`; errors name ``what`` (the
    kind of file, for the message) and the file."""
    fname = str(path)
    limit = f"{MAX_FILE_BYTES // (1024 * 1024)} MB"
    try:
        with open(path, "rb") as fh:
            st = os.fstat(fh.fileno())
            if stat.S_ISDIR(st.st_mode):
                raise SpecError("", f"is a directory, expected {what}", file=fname)
            if stat.S_ISREG(st.st_mode) and st.st_size > MAX_FILE_BYTES:
                raise SpecError("", f"the file has {st.st_size} bytes; {what} may have at most {limit}",
                                file=fname)
            data = fh.read(MAX_FILE_BYTES + 1)
    except IsADirectoryError:
        raise SpecError("", f"is a directory, expected {what}", file=fname) from None
    except FileNotFoundError:
        raise SpecError("", "no such file", file=fname) from None
    except OSError as exc:
        raise SpecError("", f"cannot read the file ({exc.strerror or exc})", file=fname) from None
    if len(data) > MAX_FILE_BYTES:
        raise SpecError("", f"more than {limit} of input; {what} may have at most {limit}", file=fname)
    return data


def read_spec_file(path: str | Path) -> tuple[object, dict[PathKey, int]]:
    """Return ``(data, lines)`` for a YAML file; raise :class:`SpecError` for anything unreadable."""
    fname = str(path)
    raw = read_bounded(path, "a YAML spec file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise SpecError("", f"not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at offset {exc.start})",
                        line=line, file=fname) from None
    data, lines = parse_yaml(text, fname)
    if data is None:
        raise SpecError("", "the file is empty, expected a mapping with 'fdi', 'name' and 'plant'", file=fname)
    return data, lines


def parse_yaml(text: str, source: str) -> tuple[object, dict[PathKey, int]]:
    """``(data, lines)`` of one YAML document given as text, under the limits above; errors name ``source``."""
    return _Builder(source).run(text)


class _Frame:
    __slots__ = ("kind", "value", "path", "line", "anchor", "start_count", "key")

    def __init__(self, kind, value, path, line, anchor, start_count):
        self.kind, self.value, self.path, self.line = kind, value, path, line
        self.anchor, self.start_count = anchor, start_count
        self.key = None


class _Builder:
    """Plain data from the parser's events (iterative: the depth of the document costs no stack)."""

    def __init__(self, fname: str):
        import yaml

        self.yaml = yaml
        self.fname = fname
        self.resolver = yaml.resolver.Resolver()
        self.constructor = yaml.constructor.SafeConstructor()
        self.lines: dict[PathKey, int] = {}
        self.anchors: dict[str, tuple[object, int]] = {}  # name -> (value, expanded size)
        self.open_anchors: set[str] = set()
        self.stack: list[_Frame] = []
        self.count = 0
        self.aliases = 0
        self.root = None
        self.documents = 0

    def error(self, path, message, line):
        return SpecError(format_path(path), message, line=line, file=self.fname)

    def run(self, text: str):
        yaml = self.yaml
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        try:
            for ev in yaml.parse(text, Loader=loader):
                self.event(ev)
        except yaml.reader.ReaderError as exc:
            line = text.count("\n", 0, exc.position) + 1
            raise SpecError("", f"not a YAML text: the character #x{exc.character:04x} is not allowed "
                            "(control characters)", line=line, file=self.fname) from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = mark.line + 1 if mark is not None else None
            problem = getattr(exc, "problem", None) or str(exc)
            raise SpecError("", f"YAML syntax error: {problem}", line=line, file=self.fname) from None
        return self.root, self.lines

    # ---- events ----------------------------------------------------------------------------------
    def event(self, ev):
        yaml = self.yaml
        line = ev.start_mark.line + 1 if ev.start_mark is not None else None
        if isinstance(ev, yaml.DocumentStartEvent):
            self.documents += 1
            if self.documents > 1:
                raise self.error((), "expected a single YAML document, found a second one ('---')", line)
        elif isinstance(ev, yaml.ScalarEvent):
            path = self.child_path(ev, line)
            if path is None:  # a mapping key
                return
            self.count_nodes(1, path, line)
            value = self.scalar(ev, path, line)
            if ev.anchor is not None:
                self.anchors[ev.anchor] = (value, 1)
            self.add(value, path, line)
        elif isinstance(ev, yaml.AliasEvent):
            self.alias(ev, line)
        elif isinstance(ev, yaml.SequenceStartEvent | yaml.MappingStartEvent):
            kind = "sequence" if isinstance(ev, yaml.SequenceStartEvent) else "mapping"
            path = self.child_path(ev, line, collection=True)
            if ev.tag not in (None, "!", _COLLECTION_TAG[kind]):
                raise self.error(path, f"YAML tag {_show_tag(ev.tag)!r} on a {kind} is not allowed; "
                                 f"a {kind} may carry only {_show_tag(_COLLECTION_TAG[kind])}", line)
            if len(self.stack) >= MAX_DEPTH:
                raise self.error(path, f"nested more than {MAX_DEPTH} levels deep (lists and mappings); "
                                 f"at most {MAX_DEPTH} levels are read", line)
            self.count_nodes(1, path, line)
            if ev.anchor is not None:
                self.open_anchors.add(ev.anchor)
            self.stack.append(_Frame(kind, [] if kind == "sequence" else {}, path, line, ev.anchor,
                                     self.count - 1))
        elif isinstance(ev, yaml.SequenceEndEvent | yaml.MappingEndEvent):
            frame = self.stack.pop()
            if frame.anchor is not None:
                self.open_anchors.discard(frame.anchor)
                self.anchors[frame.anchor] = (frame.value, self.count - frame.start_count)
            self.add(frame.value, frame.path, frame.line)

    def child_path(self, ev, line, collection=False):
        """The YAML path of the node that starts with ``ev``; None if it is a mapping key (handled here)."""
        if not self.stack:
            return ()
        top = self.stack[-1]
        if top.kind == "sequence":
            return top.path + (len(top.value),)
        if top.key is not None:
            return top.path + (top.key,)
        # the node is a key of the mapping on top
        if collection:
            raise self.error(top.path, "mapping keys must be plain names, got a list or mapping as a key", line)
        if ev.anchor is not None:
            raise self.error(top.path, f"mapping keys must be plain names, got an anchor (&{ev.anchor}) on a key",
                             line)
        key = self.scalar(ev, top.path, line, is_key=True)
        if not isinstance(key, str):
            key = str(key)
        if key in top.value:
            raise self.error(top.path + (key,), "duplicate key", line)
        top.key = key
        return None

    def add(self, value, path, line):
        """Attach a finished value to its parent (or make it the document)."""
        if not self.stack:
            self.root = value
            self.lines[path] = line
            return
        top = self.stack[-1]
        if line != top.line:
            self.lines[path] = line
        if top.kind == "sequence":
            top.value.append(value)
        else:
            top.value[top.key] = value
            top.key = None

    def count_nodes(self, n, path, line):
        self.count += n
        if self.count > MAX_NODES:
            raise self.error(path, f"the document has more than {MAX_NODES} values with its aliases expanded; "
                             f"at most {MAX_NODES} are read", line)

    def alias(self, ev, line):
        if self.stack and self.stack[-1].kind == "mapping" and self.stack[-1].key is None:
            raise self.error(self.stack[-1].path, f"mapping keys must be plain names, got an alias (*{ev.anchor})",
                             line)
        path = self.child_path(ev, line, collection=True)
        if ev.anchor in self.open_anchors:
            raise self.error(path, f"recursive alias *{ev.anchor} (it is used inside the collection it names)",
                             line)
        if ev.anchor not in self.anchors:
            raise self.error(path, f"undefined alias *{ev.anchor} (no anchor &{ev.anchor} before it)", line)
        self.aliases += 1
        if self.aliases > MAX_ALIASES:
            raise self.error(path, f"more than {MAX_ALIASES} aliases (*name); at most {MAX_ALIASES} are read",
                             line)
        value, size = self.anchors[ev.anchor]
        self.count_nodes(size, path, line)
        self.add(value, path, line)

    # ---- scalars ---------------------------------------------------------------------------------
    def scalar(self, ev, path, line, is_key=False):
        yaml = self.yaml
        where = "key" if is_key else "value"
        tag = ev.tag
        if tag is None and ev.implicit[0]:
            if _PLAIN_FLOAT.fullmatch(ev.value):
                return float(ev.value)
            if _PLAIN_INT.fullmatch(ev.value) and len(ev.value) <= _INT_DIGITS:
                return int(ev.value)
        if tag in (None, "!"):
            tag = self.resolver.resolve(yaml.ScalarNode, ev.value, ev.implicit)
            if tag == _CORE + "merge":
                raise self.error(path, "YAML merge keys (<<) are not supported; write the keys out", line)
            if tag in _IMPLICIT_AS_TEXT or tag not in _SCALAR_TAGS:
                return ev.value
        elif tag not in _SCALAR_TAGS:
            raise self.error(path, f"YAML tag {_show_tag(tag)!r} on a {where} is not allowed; scalars may carry "
                             "only !!str, !!int, !!float, !!bool or !!null", line)
        if tag == _CORE + "str":
            return ev.value
        if tag == _CORE + "null":
            if ev.value not in _NULLS:
                raise self.error(path, f"expected an empty value for !!null, got {ev.value!r}", line)
            return None
        node = yaml.ScalarNode(tag, ev.value)
        try:
            return self.constructor.yaml_constructors[tag](self.constructor, node)
        except (ValueError, KeyError, IndexError, TypeError, OverflowError, yaml.YAMLError):
            shown = ev.value if len(ev.value) <= 40 else ev.value[:40] + "..."
            kind = {"int": "an integer", "float": "a number", "bool": "true or false"}[tag[len(_CORE):]]
            if ev.tag in (None, "!"):
                raise self.error(path, f"cannot read {shown!r} as {kind}", line) from None
            raise self.error(path, f"expected {kind} for {_show_tag(tag)}, got {shown!r}", line) from None
