"""Sphinx extension: reference pages generated from fdi itself at build time.

* ``.. fdi-spec-reference::`` — every key of the spec format, from the schema tree
  (:data:`fdi_cli.spec.format.SPEC`): type, required or default, allowed values, description and an
  example taken from the bundled benchmark specs.
* ``.. fdi-methods::`` — the design methods of the registry, grouped by book chapter, one section per
  method (summary, conditions, options).
* ``.. fdi-cli::`` — every command of ``fdi`` with its arguments and options, from the click group.
* ``:method:`name``` — a link to a method's section; old names are accepted if the registry lists them
  as aliases, and an unknown name is a build warning.

The ``*_rst`` functions return reST text; the tests call them too.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml
from docutils import nodes
from docutils.parsers.rst import Directive
from docutils.statemachine import StringList
from sphinx import addnodes
from sphinx.util.nodes import nested_parse_with_titles

ROOT = Path(__file__).resolve().parents[2]
BENCHMARKS = ROOT / "specs" / "benchmarks"

# Ding (2008), the chapters that hold design methods.
CHAPTERS = {
    5: "Basic residual generation methods",
    6: "Perfect unknown input decoupling",
    7: "Residual generation with enhanced robustness against unknown inputs",
    8: "Residual generation with enhanced robustness against model uncertainties",
    12: "Integrated design of fault detection systems",
    13: "Fault isolation schemes",
    14: "On fault identification",
}


# --------------------------------------------------------------------------------------------- schema
def _bounds(node) -> str:
    parts = []
    for attr, op in (("minimum", ">="), ("exclusive_minimum", ">"), ("maximum", "<=")):
        val = getattr(node, attr, None)
        if val is not None:
            parts.append(f"{op} {val:g}")
    return " " + ", ".join(parts) if parts else ""


def type_text(node) -> str:
    """A short description of what a schema node accepts."""
    kind = type(node).__name__
    if kind == "Num":
        return ("whole number" if node.integer else "number") + _bounds(node)
    if kind == "Str":
        return "name" if node.pattern else "text"
    if kind == "Bool":
        return "true or false"
    if kind == "Matrix":
        return "square matrix" if node.square else "matrix"
    if kind == "Vector":
        return "list of numbers"
    if kind == "Poles":
        return "list of poles (numbers or texts such as '-1+2j')"
    if kind == "List":
        return f"list of {type_text(node.item)}" + (f" (at least {node.min_len})" if node.min_len > 1 else "")
    if kind == "Map":
        return "mapping"
    if kind == "Dict":
        return f"mapping from names to {type_text(node.value)}"
    if kind == "AnyOf":
        return " or ".join(type_text(a) for a in node.alts)
    if kind == "AnyValue":
        return "any value"
    return node.json_schema().get("type", "value")  # a node type added later: its JSON Schema type


def _maps_below(node):
    """The Map nodes a value of this node may contain directly (lists and alternatives looked through)."""
    kind = type(node).__name__
    if kind == "Map":
        return [node]
    if kind == "List":
        return _maps_below(node.item)
    if kind == "Dict":
        return _maps_below(node.value)
    if kind == "AnyOf":
        return [m for a in node.alts for m in _maps_below(a)]
    return []


def _suffix(node) -> str:
    kind = type(node).__name__
    if kind == "List":
        return "[]" + _suffix(node.item)
    if kind == "Dict":
        return ".<name>" + _suffix(node.value)
    return ""


def text(s: str) -> str:
    """Plain text as reST: markup characters escaped, `quoted` spans as literals."""
    parts = re.split(r"`([^`]+)`", s)
    return "".join(f"``{p}``" if i % 2 else re.sub(r"([\\*|_\[\]<>])", r"\\\1", p) for i, p in enumerate(parts))


def sentence(s: str) -> str:
    return text(s.strip().rstrip(".")) + "."


def anchor(prefix: str, path: str) -> str:
    return prefix + "-" + (re.sub(r"[^a-z0-9]+", "-", path.lower()).strip("-") or "top")


def _literal(value) -> str:
    text = yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
    text = text.removesuffix("\n...").strip()
    return f"``{text}``" if len(text) <= 70 else ""


def _flatten(value, path: str, out: dict, name: str) -> None:
    """First example value per dotted key path (list indices written as [])."""
    out.setdefault(path, (value, name))
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(v, f"{path}.{k}" if path else k, out, name)
    elif isinstance(value, list) and value and isinstance(value[0], dict):
        for v in value:
            _flatten(v, path + "[]", out, name)


def benchmark_examples() -> dict:
    out: dict = {}
    for f in sorted(BENCHMARKS.glob("*.yaml")):
        _flatten(yaml.safe_load(f.read_text()), "", out, f.name)
    return out


def _field_rst(key: str, f, path: str, examples: dict, link: bool) -> list[str]:
    node = f.node
    head = f"``{key}`` — {type_text(node)}"
    if f.required:
        head += ", **required**"
    elif f.default not in (None, [], {}):
        head += f", default {_literal(f.default) or 'see below'}"
    body = []
    if node.doc:
        body.append(sentence(node.doc))
    enum = getattr(node, "enum", None)
    if enum:
        body.append("Allowed values: " + ", ".join(f"``{v}``" for v in enum) + ".")
    maps = _maps_below(node)
    free_text = type(node).__name__ == "Str" and not enum and not node.pattern
    if path in examples and not maps and not free_text:
        value, name = examples[path]
        lit = _literal(value)
        if lit:
            body.append(f"Example ({name}): {lit}.")
    if maps and link:
        body.append(f"See :ref:`{anchor('spec', path)}`.")
    lines = [head, "    " + (" ".join(body) if body else "(no description)"), ""]
    if maps and not link:  # nested keys in place (method options have no sections of their own)
        lines += ["    " + s if s else "" for m in maps for s in fields_rst(m, path, examples, link)]
    return lines


def fields_rst(m, path: str = "", examples: dict | None = None, link: bool = True) -> list[str]:
    """A definition list of the fields of one Map. path: its dotted path (for the examples); link: refer
    to the section of a nested mapping (spec reference) instead of listing its keys in place."""
    examples = examples or {}
    lines = []
    for key, f in m.fields.items():
        sub = f"{path}.{key}" if path else key
        lines += _field_rst(key, f, sub + _suffix(f.node), examples, link)
    for group in m.exclusive:
        lines += [f"Give at most one of {', '.join(f'``{k}``' for k in group)}.", ""]
    return lines


def _title(text: str, char: str) -> list[str]:
    return [text, char * len(text), ""]


def spec_reference_rst() -> str:
    from fdi_cli.spec.format import SPEC

    examples = benchmark_examples()
    lines: list[str] = []
    todo = [("", SPEC)]
    while todo:  # breadth first; a mapping used in several places gets a section at each
        path, m = todo.pop(0)
        lines += [f".. _{anchor('spec', path)}:", ""]
        lines += _title(f"``{path}``" if path else "Top level", "-")
        if m.doc:
            lines += [sentence(m.doc), ""]
        lines += fields_rst(m, path, examples)
        for key, f in m.fields.items():
            sub = (f"{path}.{key}" if path else key) + _suffix(f.node)
            todo += [(sub, sm) for sm in _maps_below(f.node)]
    return "\n".join(lines)


# -------------------------------------------------------------------------------------------- methods
def chapter_of(method) -> int:
    """The book chapter of a method: its ``chapter`` attribute, else the first number of its section."""
    ch = getattr(method, "chapter", None)
    where = str(ch) if ch is not None else method.section.replace("Ding 2008", "")
    m = re.search(r"\b(\d{1,2})(?:\.\d+)*\b", where)
    if m is None:
        raise ValueError(f"method {method.name}: no chapter in {where!r}")
    return int(m.group(1))


def methods_rst() -> str:
    from fdi_cli.design.registry import all_methods

    by_chapter: dict[int, list] = {}
    for m in all_methods():
        by_chapter.setdefault(chapter_of(m), []).append(m)
    lines: list[str] = []
    for ch in sorted(by_chapter):
        lines += _title(f"Chapter {ch}: {CHAPTERS.get(ch, '')}".rstrip(": "), "-")
        for m in sorted(by_chapter[ch], key=lambda m: m.name):
            lines += [f".. _{anchor('method', m.name)}:", ""] + _title(f"``{m.name}``", "~")
            summary = re.sub(r"^[a-z]{3,}\b", lambda w: w.group().capitalize(), m.summary)
            lines += [f"*{text(m.section)}.* {sentence(summary)}", ""]
            aliases = getattr(m, "aliases", ())
            if aliases:
                lines += ["Also accepted as " + ", ".join(f"``{a}``" for a in aliases) + ".", ""]
            lines += [f"**Applies when:** {sentence(m.conditions)}", ""]
            if m.invariance:
                lines += [f"**Plant writing:** {sentence(m.invariance)}", ""]
            if m.uses_uncertainty:
                lines += ["Designs for the declared ``uncertainty``.", ""]
            if m.options.fields:
                lines += ["**Options** (``design.options``):", ""] + fields_rst(m.options, link=False)
    return "\n".join(lines)


def method_names() -> dict[str, str]:
    """Every accepted method name (and alias) → the canonical name."""
    from fdi_cli.design.registry import all_methods

    out = {}
    for m in all_methods():
        out[m.name] = m.name
        out.update({a: m.name for a in getattr(m, "aliases", ())})
    return out


# ------------------------------------------------------------------------------------------------ cli
def cli_rst() -> str:
    import inspect

    import click

    from fdi_cli.cli import main

    lines: list[str] = []
    with click.Context(main, info_name="fdi") as top:
        lines += [sentence(inspect.cleandoc(main.help)), ""]
        for name in main.list_commands(top):
            cmd = main.get_command(top, name)
            with click.Context(cmd, info_name=name, parent=top) as ctx:
                usage = " ".join(cmd.collect_usage_pieces(ctx))
                lines += [f".. _cli-{name}:", ""] + _title(f"``fdi {name}``", "-")
                lines += ["::", "", f"    fdi {name} {usage}", ""]
                lines += [sentence(cmd.help), ""]
                for p in cmd.get_params(ctx):
                    if isinstance(p, click.Argument):
                        what = p.human_readable_name + (" ..." if p.nargs == -1 else "")
                        lines += [f"``{what}``", "    argument" + (", required" if p.required else ""), ""]
                    else:
                        opts, help_text = p.get_help_record(ctx)
                        lines += [f"``{opts}``", f"    {text(help_text or '(no description)')}", ""]
    return "\n".join(lines)


# -------------------------------------------------------------------------------------------- sphinx
def _generated(fn):
    class _Directive(Directive):
        def run(self):
            node = nodes.container()
            nested_parse_with_titles(self.state, StringList(fn().splitlines(), source=f"<{fn.__name__}>"), node)
            return node.children

    return _Directive


def method_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    names = method_names()
    if text not in names:
        msg = inliner.reporter.warning(f"unknown design method {text!r} (not in `fdi methods`)", line=lineno)
        return [inliner.problematic(rawtext, rawtext, msg)], [msg]
    ref = addnodes.pending_xref("", nodes.literal(text, text), refdomain="std", reftype="ref",
                                reftarget=anchor('method', names[text]), refexplicit=True, refwarn=True)
    return [ref], []


def setup(app):
    app.add_directive("fdi-spec-reference", _generated(spec_reference_rst))
    app.add_directive("fdi-methods", _generated(methods_rst))
    app.add_directive("fdi-cli", _generated(cli_rst))
    app.add_role("method", method_role)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
