"""One document model, two writers: report.md (figures and tables as files beside it) and a
self-contained report.html (figures embedded as data URIs, inline CSS, no script, nothing fetched;
it links the CSV, LaTeX and figure files beside it).

The page fits a 1280-px window: a table or figure wider than the text column scrolls inside its own
wrapper (``div.scroll``), and figures are shown at their own pixel size, so their labels read at 100%
zoom (never scaled down to the column).
"""

from __future__ import annotations

import base64
import html
import os
from dataclasses import dataclass, field
from pathlib import Path

from aobench.report.figures import SavedFigure
from aobench.report.tables import Table


@dataclass
class Heading:
    level: int
    text: str


@dataclass
class Text:
    text: str


@dataclass
class Code:
    text: str


@dataclass
class Items:
    items: list[str]


@dataclass
class Warning_:
    title: str
    items: list[str] = field(default_factory=list)


@dataclass
class TableBlock:
    table: Table
    files: dict[str, Path]


@dataclass
class FigureBlock:
    figure: SavedFigure


Block = Heading | Text | Code | Items | Warning_ | TableBlock | FigureBlock


def _rel(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path, base)).as_posix()


def to_markdown(blocks: list[Block], base: Path) -> str:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Text):
            out.append(b.text)
        elif isinstance(b, Code):
            out.append("```\n" + b.text.rstrip("\n") + "\n```")
        elif isinstance(b, Items):
            out.append("\n".join(f"- {_md_item(i)}" for i in b.items))
        elif isinstance(b, Warning_):
            lines = [f"> **{b.title}**"]
            if b.items:
                lines.append(">")
                lines += [f"> - {_md_item(i)}" for i in b.items]
            out.append("\n".join(lines))
        elif isinstance(b, TableBlock):
            t = b.table
            parts = [f"**{t.title}**", "", t.markdown_text()]
            links = ", ".join(f"[{fmt.upper()}]({_rel(p, base)})" for fmt, p in b.files.items())
            parts += ["", (t.caption + " " if t.caption else "") + f"({links})"]
            out.append("\n".join(parts))
        elif isinstance(b, FigureBlock):
            f = b.figure
            links = ", ".join(f"[{fmt.upper()}]({_rel(p, base)})" for fmt, p in f.paths.items() if p != f.shown)
            out.append(f"![{f.alt}]({_rel(f.shown, base)})\n\n*{f.caption}*" + (f" ({links})" if links else ""))
    return "\n\n".join(out) + "\n"


def _md_item(text: str) -> str:
    # An error text can hold newlines and backticks: keep each item one line.
    return " ".join(str(text).split())


# What report.html embeds: plots as SVG, image grids as PNG, animations as GIF (aobench/report/temporal.py).
MIME = {".svg": "image/svg+xml", ".png": "image/png", ".gif": "image/gif"}

CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; max-width: 1200px; margin: 2em auto;
       padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 2em; }
.scroll { max-width: 100%; overflow-x: auto; }
table { border-collapse: collapse; margin: .6em 0; font-size: .85em; }
th, td { padding: .25em .6em; border-bottom: 1px solid #ddd; text-align: left; vertical-align: top; }
thead th { border-bottom: 2px solid #444; } td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 1em 0; } figure img { max-width: none; height: auto; border: 1px solid #eee; display: block; }
figcaption, .caption { font-size: .85em; color: #555; }
pre { background: #f6f6f6; padding: .6em; overflow-x: auto; white-space: pre-wrap; }
.warn { border-left: 4px solid #d9822b; background: #fff6ec; padding: .4em 1em; margin: 1em 0; }
.tabletitle { font-weight: 600; margin-top: 1em; }
"""


def _links(files: dict[str, Path], base: Path, skip: str = "") -> str:
    return ", ".join(
        f'<a href="{html.escape(_rel(p, base))}">{html.escape(p.name)}</a>' for fmt, p in files.items() if fmt != skip
    )


def to_html(blocks: list[Block], title: str, base: Path) -> str:
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{CSS}</style></head><body>",
    ]
    e = html.escape
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{e(b.text)}</h{b.level}>")
        elif isinstance(b, Text):
            out.append(f"<p>{e(b.text)}</p>")
        elif isinstance(b, Code):
            out.append(f"<pre>{e(b.text)}</pre>")
        elif isinstance(b, Items):
            out.append("<ul>" + "".join(f"<li>{e(str(i))}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Warning_):
            items = "<ul>" + "".join(f"<li>{e(str(i))}</li>" for i in b.items) + "</ul>" if b.items else ""
            out.append(f'<div class="warn"><strong>{e(b.title)}</strong>{items}</div>')
        elif isinstance(b, TableBlock):
            t = b.table
            out.append(f'<div class="tabletitle">{e(t.title)}</div>')
            out.append(t.html_text())
            out.append(f'<p class="caption">{e(t.caption)} (files: {_links(b.files, base)})</p>')
        elif isinstance(b, FigureBlock):
            f = b.figure
            data = base64.b64encode(f.shown.read_bytes()).decode("ascii")
            mime = MIME[f.shown.suffix]
            out.append(
                f'<figure><div class="scroll"><img alt="{e(f.alt)}" src="data:{mime};base64,{data}"></div>'
                f"<figcaption>{e(f.caption)} (files: {_links(f.paths, base)})</figcaption></figure>"
            )
    out.append("</body></html>")
    return "\n".join(out) + "\n"
