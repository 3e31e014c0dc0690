"""One document model, two writers: report.md (figures and tables as files beside it) and a
self-contained report.html (figures embedded as data URIs, inline CSS, no script, nothing fetched;
it links the CSV, LaTeX and figure files beside it).

Navigation (docs/reports.md, "Layout"): every heading gets an anchor (GitHub's rule: lower case,
punctuation dropped, spaces as hyphens, ``-1``, ``-2`` for repeats, so report.md's links work
where GitHub renders it too) and a ``Contents`` block lists the sections with links; long
diagnostic tables are folded in ``<details>``; figures meant side by side go in a ``Row``, which
wraps.

The page fits a 1280-px window without sideways scrolling: tables wrap their cells (a text cell,
at least 5.5 em wide, breaks inside a word where it must; a number never),
figures are drawn to fit the text column (``TEXT_PX``) and are shown at their own pixel size, so
their labels read at 100% zoom; each links to its file. A table or figure that still does not
fit scrolls inside its own wrapper (``div.scroll``) rather than widening the page.
"""

from __future__ import annotations

import base64
import html
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

from aobench.report.figures import SavedFigure
from aobench.report.tables import Table

# The widest a figure may be drawn to show at its own size in report.html: the body's 1200-px
# maximum less its padding, at a 1280-px window (CSS below).
TEXT_PX = 1160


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
class Link:
    """A file linked by its path (made relative to the report), with a note after it."""

    path: Path
    note: str = ""
    text: str | None = None  # shown instead of the path


@dataclass
class Items:
    items: list  # str or Link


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


@dataclass
class Details:
    """Blocks folded under a one-line summary (HTML ``<details>``, which GitHub's Markdown renders too)."""

    summary: str
    blocks: list


@dataclass
class Row:
    """Figures side by side, wrapping onto the next line where the column is full (report.html)."""

    blocks: list


@dataclass
class Contents:
    """The table of contents: every level-2 heading after it, with its level-3 headings on one line."""


Block = Heading | Text | Code | Items | Warning_ | TableBlock | FigureBlock | Details | Row | Contents


def _rel(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path, base)).as_posix()


class Anchors:
    """Heading anchors as GitHub makes them: lower case, characters other than letters, digits,
    spaces, hyphens and underscores dropped, spaces as hyphens; a repeat gets -1, -2, ..."""

    def __init__(self) -> None:
        self.seen: dict[str, int] = {}

    def __call__(self, text: str) -> str:
        base = re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-") or "section"
        n = self.seen.get(base, 0)
        self.seen[base] = n + 1
        return base if n == 0 else f"{base}-{n}"


def _walk(blocks: list):
    for b in blocks:
        yield b
        if isinstance(b, Details | Row):
            yield from _walk(b.blocks)


def _outline(blocks: list) -> tuple[dict[int, str], list[tuple[Heading, str, list[tuple[Heading, str]]]]]:
    """Every heading's anchor (by id of the block) and the contents: the level-2 headings after the
    Contents block, each with its level-3 headings."""
    anchors, names = Anchors(), {}
    toc: list = []
    after = False
    for b in _walk(blocks):
        if isinstance(b, Contents):
            after = True
        if not isinstance(b, Heading):
            continue
        names[id(b)] = anchors(b.text)
        if not after:
            continue
        if b.level == 2:
            toc.append((b, names[id(b)], []))
        elif b.level == 3 and toc:
            toc[-1][2].append((b, names[id(b)]))
    return names, toc


def to_markdown(blocks: list[Block], base: Path) -> str:
    _names, toc = _outline(blocks)
    return "\n\n".join(_md_blocks(blocks, base, toc)) + "\n"


def _md_blocks(blocks: list, base: Path, toc: list) -> list[str]:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Text):
            out.append(b.text)
        elif isinstance(b, Code):
            out.append("```\n" + b.text.rstrip("\n") + "\n```")
        elif isinstance(b, Items):
            out.append("\n".join(f"- {_md_item(i, base)}" for i in b.items))
        elif isinstance(b, Warning_):
            lines = [f"> **{b.title}**"]
            if b.items:
                lines.append(">")
                lines += [f"> - {_md_item(i, base)}" for i in b.items]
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
        elif isinstance(b, Details):
            # Blank lines around the folded blocks: GitHub renders Markdown inside <details> only then.
            inner = "\n\n".join(_md_blocks(b.blocks, base, toc))
            out.append(f"<details><summary>{html.escape(b.summary)}</summary>\n\n{inner}\n\n</details>")
        elif isinstance(b, Row):
            out += _md_blocks(b.blocks, base, toc)
        elif isinstance(b, Contents):
            lines = ["**Contents**", ""]
            for h, anchor, subs in toc:
                line = f"- [{h.text}](#{anchor})"
                if subs:
                    line += ": " + ", ".join(f"[{s.text}](#{a})" for s, a in subs)
                lines.append(line)
            out.append("\n".join(lines))
    return out


def _md_item(item, base: Path) -> str:
    if isinstance(item, Link):
        text = item.text or _rel(item.path, base)
        return f"[{text}]({_rel(item.path, base)})" + (f": {_md_item(item.note, base)}" if item.note else "")
    # An error text can hold newlines and backticks: keep each item one line.
    return " ".join(str(item).split())


# What report.html embeds: plots as SVG, image grids as PNG, animations as GIF (aobench/report/temporal.py).
MIME = {".svg": "image/svg+xml", ".png": "image/png", ".gif": "image/gif"}

CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; max-width: 1200px; margin: 2em auto;
       padding: 0 1em; color: #222; line-height: 1.45; box-sizing: border-box; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 2em; }
.scroll { max-width: 100%; overflow-x: auto; }
table { border-collapse: collapse; margin: .6em 0; font-size: .78em; max-width: 100%; }
th, td { padding: .25em .35em; border-bottom: 1px solid #ddd; text-align: left; vertical-align: top; }
td { overflow-wrap: anywhere; min-width: 5.5em; } td.num { overflow-wrap: normal; min-width: 0; }
thead th { border-bottom: 2px solid #444; } td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 1em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #eee; display: block; }
figcaption, .caption { font-size: .85em; color: #555; }
pre { background: #f6f6f6; padding: .6em; overflow-x: auto; white-space: pre-wrap; }
.warn { border-left: 4px solid #d9822b; background: #fff6ec; padding: .4em 1em; margin: 1em 0; }
.tabletitle { font-weight: 600; margin-top: 1em; }
.row { display: flex; flex-wrap: wrap; gap: 0 1.2em; align-items: flex-start; }
.row > figure { flex: 0 1 auto; max-width: 100%; }
.row > figure > figcaption { contain: inline-size; }  /* as wide as its figure, never widening it */
nav.toc { background: #f7f7f7; padding: .4em 1em; border: 1px solid #e4e4e4; }
nav.toc ul { margin: .2em 0; padding-left: 1.2em; } nav.toc .sub { font-size: .9em; color: #555; }
details { margin: .6em 0; } details > summary { cursor: pointer; font-weight: 600; }
h2, h3 { scroll-margin-top: .5em; }
"""


def _links(files: dict[str, Path], base: Path, skip: str = "") -> str:
    return ", ".join(
        f'<a href="{html.escape(_rel(p, base))}">{html.escape(p.name)}</a>' for fmt, p in files.items() if fmt != skip
    )


SVG_SAFE = "".join(chr(c) for c in range(32, 127) if chr(c) not in "%#&'")


def data_uri(path: Path) -> str:
    """A figure file as a data: URI. SVG as percent-encoded UTF-8 text, not base64: the grids' SVG
    holds its cells as base64 PNG already, and base64 over base64 would cost a third more again."""
    data = path.read_bytes()
    mime = MIME[path.suffix]
    if path.suffix == ".svg":
        # The src attribute is single-quoted: every printable ASCII character stays as it is but those
        # that would end the attribute (') or the URI's data (#), start a character reference (&) or
        # an escape (%); line breaks, which a URL parser drops, and non-ASCII text are %-escaped.
        return f"data:{mime};charset=utf-8," + quote(data.decode("utf-8"), safe=SVG_SAFE)
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")


def to_html(blocks: list[Block], title: str, base: Path) -> str:
    names, toc = _outline(blocks)
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{CSS}</style></head><body>",
    ]
    out += _html_blocks(blocks, base, names, toc)
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def _html_item(item, base: Path) -> str:
    e = html.escape
    if isinstance(item, Link):
        href = _rel(item.path, base)
        return f'<a href="{e(href)}">{e(item.text or href)}</a>' + (f": {e(item.note)}" if item.note else "")
    return e(str(item))


def _html_blocks(blocks: list, base: Path, names: dict[int, str], toc: list) -> list[str]:
    e = html.escape
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f'<h{b.level} id="{e(names[id(b)])}">{e(b.text)}</h{b.level}>')
        elif isinstance(b, Text):
            out.append(f"<p>{e(b.text)}</p>")
        elif isinstance(b, Code):
            out.append(f"<pre>{e(b.text)}</pre>")
        elif isinstance(b, Items):
            out.append("<ul>" + "".join(f"<li>{_html_item(i, base)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Warning_):
            items = "<ul>" + "".join(f"<li>{_html_item(i, base)}</li>" for i in b.items) + "</ul>" if b.items else ""
            out.append(f'<div class="warn"><strong>{e(b.title)}</strong>{items}</div>')
        elif isinstance(b, TableBlock):
            t = b.table
            out.append(f'<div class="tabletitle">{e(t.title)}</div>')
            out.append(t.html_text())
            out.append(f'<p class="caption">{e(t.caption)} (files: {_links(b.files, base)})</p>')
        elif isinstance(b, FigureBlock):
            f = b.figure
            # The picture links its own file: opened alone it zooms without the page's column.
            out.append(
                f'<figure><div class="scroll"><a href="{e(_rel(f.shown, base))}"><img alt="{e(f.alt)}" '
                f"src='{data_uri(f.shown)}'></a></div>"
                f"<figcaption>{e(f.caption)} (files: {_links(f.paths, base)})</figcaption></figure>"
            )
        elif isinstance(b, Details):
            out.append(f"<details><summary>{e(b.summary)}</summary>")
            out += _html_blocks(b.blocks, base, names, toc)
            out.append("</details>")
        elif isinstance(b, Row):
            out.append('<div class="row">')
            out += _html_blocks(b.blocks, base, names, toc)
            out.append("</div>")
        elif isinstance(b, Contents):
            entries = []
            for h, anchor, subs in toc:
                sub = ""
                if subs:
                    sub = ': <span class="sub">' + " · ".join(f'<a href="#{e(a)}">{e(s.text)}</a>' for s, a in subs) + "</span>"
                entries.append(f'<li><a href="#{e(anchor)}">{e(h.text)}</a>{sub}</li>')
            out.append(f'<nav class="toc"><strong>Contents</strong><ul>{"".join(entries)}</ul></nav>')
    return out
