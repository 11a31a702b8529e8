"""The texts of ``fdi methods``: one method's row and full entry, one line per method, and which methods apply to a
spec's plant (:func:`fdi_cli.design.registry.applicability_rows`). Pure formatting of registry data; the command
line prints them."""

from __future__ import annotations


def method_row(m) -> dict:
    """A method's ``fdi methods --json`` row.

    Parameters
    ----------
    m : Method
        A registered method.

    Returns
    -------
    dict
        name, chapter, family, section, section_number, summary, conditions, options (name → doc), aliases, cost,
        invariance (how the default design depends on the plant's state coordinates and output units, where stated).
    """
    return {"name": m.name, "chapter": m.chapter, "family": m.family, "section": m.section,
            "section_number": list(m.section_number), "summary": m.summary, "conditions": m.conditions,
            "options": {k: f.node.doc or "" for k, f in m.options.fields.items()}, "aliases": list(m.aliases),
            "cost": m.cost, "invariance": m.invariance}


def method_entry(r: dict) -> str:
    """The full entry of one method (``fdi methods NAME``) from its :func:`method_row`.

    Parameters
    ----------
    r : dict

    Returns
    -------
    str
    """
    lines = [r["name"] + (f"  (also: {', '.join(r['aliases'])})" if r["aliases"] else ""),
             f"    {r['section']}  [Ch. {r['chapter']}, family {r['family']}, cost {r['cost']}]",
             f"    {r['summary']}", f"    applies when: {r['conditions']}"]
    lines += [f"    option {k}: {doc}" for k, doc in r["options"].items()] or ["    no options"]
    if r["invariance"]:
        lines.append(f"    plant writing: {r['invariance']}")
    return "\n".join(lines)


def truncate(text: str, width: int) -> str:
    """One line of at most ``width`` characters, cut at a word boundary with an ellipsis.

    Parameters
    ----------
    text : str
    width : int

    Returns
    -------
    str
    """
    text = " ".join(text.split())
    if len(text) <= width:
        return text
    cut = text[: width - 1]
    space = cut.rfind(" ")
    if space > width // 2:
        cut = cut[:space]
    return cut.rstrip(" ,;:(") + "…"


def applicability_lines(spec_name: str, rows: list[dict]) -> list[str]:
    """``fdi methods SPEC`` as text: a count, then per method "applies" or "no: <the failed condition>".

    Parameters
    ----------
    spec_name : str
    rows : list of dict
        :func:`fdi_cli.design.registry.applicability_rows`.

    Returns
    -------
    list of str
    """
    width = max(len(r["name"]) for r in rows)
    out = [f"{spec_name}: {sum(r['applies'] for r in rows)} of {len(rows)} methods apply with their default options"]
    for r in rows:
        verdict = "applies" if r["applies"] else truncate(f"no: {r['reason']}", 100)
        out.append(f"  Ch. {r['chapter']:<2} {r['name']:<{width}}  {verdict}")
    return out
