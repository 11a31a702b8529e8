"""Self-contained HTML from the Markdown report: images embedded as base64 data URIs.

A deliberately small Markdown subset is rendered (headings, paragraphs, pipe tables, bullet
lists, images, inline code, links to the report's own sections, the summary box of '> ' lines) — exactly what :mod:`fdi_cli.report.markdown` emits.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from fdi_cli.report.markdown import SIGNATURE_MARKS, anchor

_CSS = """body{font-family:system-ui,sans-serif;max-width:980px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}th,td{border:1px solid #bbb;padding:.25em .6em;
text-align:left}th{background:#eee}code{background:#f3f3f3;padding:0 .2em}img{max-width:100%}
.fail{color:#b00;font-weight:bold}.ok{color:#070;font-weight:bold}
.summary{border:1px solid #888;background:#f6f8fa;padding:.2em 1em;margin:1em 0}
td.sig1{background:#2a7f3f;color:#fff;text-align:center}td.sig0{background:#f2f2f2;color:#999;text-align:center}"""

#: the marks of the signature table and the heat-map class of their cells
_SIGNATURE_CELLS = {SIGNATURE_MARKS["1"]: "sig1", SIGNATURE_MARKS["0"]: "sig0"}


def _cell(c: str) -> str:
    cls = _SIGNATURE_CELLS.get(c)
    return f"<td class='{cls}'>{_inline(c)}</td>" if cls else f"<td>{_inline(c)}</td>"


def _inline(text: str) -> str:
    text = html.escape(text)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", text)
    text = re.sub(r"\[([^\]]+)\]\((#[^)\s]*)\)", r"<a href='\2'>\1</a>", text)  # links within the report
    return text


def render_html(md: str, folder: Path, title: str) -> str:
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
           f"<style>{_CSS}</style></head><body>"]
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            title = line[level:].strip()
            out.append(f"<h{level} id='{html.escape(anchor(title))}'>{_inline(title)}</h{level}>")
        elif line.startswith("> "):
            out.append("<div class='summary'>")
            while i < len(lines) and lines[i].startswith("> "):
                out.append(f"<p>{_inline(lines[i][2:])}</p>")
                i += 1
            out.append("</div>")
            continue
        elif line.startswith("!["):
            m = re.match(r"!\[(.*?)\]\((.*?)\)", line)
            data = base64.b64encode((folder / m.group(2)).read_bytes()).decode()
            out.append(f"<p><img alt='{html.escape(m.group(1))}' src='data:image/png;base64,{data}'></p>")
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            out.append("<table><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in rows[0]) + "</tr>")
            for r in rows[2:]:
                out.append("<tr>" + "".join(_cell(c) for c in r) + "</tr>")
            out.append("</table>")
            continue
        elif line.startswith("- "):
            out.append("<ul>")
            while i < len(lines) and lines[i].startswith("- "):
                out.append(f"<li>{_inline(lines[i][2:])}</li>")
                i += 1
            out.append("</ul>")
            continue
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
        i += 1
    out.append("</body></html>")
    return "\n".join(out)
