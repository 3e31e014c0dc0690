"""Shared pieces of a report's output: the folder layout and the writer that files figures and tables.

Layout of a report written to OUT (the run folder, or ``--out``)::

    OUT/report.md                        Markdown; links the files below
    OUT/report.html                      self-contained: figures embedded, no network
    OUT/report/figures/<name>.svg|png     a plot as SVG, an image grid as PNG; --formats adds png, svg, pdf
    OUT/report/figures/<name>.csv        the data behind a plot
    OUT/report/tables/<name>.csv|tex     every table: CSV (full precision) and LaTeX (booktabs)
    OUT/report/paper/                    with --paper: <name>.1col|2col.svg|pdf, the tables' .tex, figures.tex
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aobench.fileio import atomic_write
from aobench.report import document as doc
from aobench.report.figures import (
    COLUMNS,
    DEFAULT_FORMATS,
    PAPER_DPI,
    SavedFigure,
    figure_paths,
    image_figure,
    native_format,
    paper_path,
    save_figure,
    save_image,
    save_paper,
    write_paper_index,
)
from aobench.report.tables import Table
from aobench.results import layout


def slug(*parts: str) -> str:
    """A file-name-safe name: scene and camera names may hold any character."""
    return "__".join(re.sub(r"[^A-Za-z0-9_.-]+", "-", str(p)).strip("-") or "x" for p in parts)


@dataclass
class Files:
    """What a report wrote."""

    out: Path
    markdown: Path | None = None
    html: Path | None = None
    figures: list[SavedFigure] = field(default_factory=list)
    tables: list[Path] = field(default_factory=list)
    data: list[Path] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)  # what the reported run(s) lack (incomplete runs)
    left_out: list[str] = field(default_factory=list)  # damaged files of the run(s) and what was left out for each
    formats: tuple[str, ...] = DEFAULT_FORMATS  # copies beside each figure's own format (docs/reports.md, "Reports")
    progress: Callable[[str], None] | None = field(default=None, repr=False)  # one line per step of the report
    paper: bool = False  # --paper: each figure also as PDF and SVG for one and two columns (report/paper/)
    paper_figures: list = field(default_factory=list)  # (name, caption, columns, PDF path) of each paper figure
    paper_files: list[Path] = field(default_factory=list)  # every file under report/paper/, once written
    _jobs: list = field(default_factory=list, repr=False)  # figures queued by later()
    _pinned: list = field(default_factory=list, repr=False)  # those that must run in this process

    def say(self, message: str) -> None:
        if self.progress is not None:
            self.progress(message)

    @property
    def figures_dir(self) -> Path:
        return self.out / layout.REPORT_FILES / "figures"

    @property
    def tables_dir(self) -> Path:
        return self.out / layout.REPORT_FILES / "tables"

    def table(self, table: Table) -> doc.TableBlock:
        paths = table.write(self.tables_dir)
        self.tables += list(paths.values())
        return doc.TableBlock(table, paths)

    def figure(self, fig, name: str, caption: str, alt: str, paper: Callable[[float], Any] | None = None) -> doc.FigureBlock:
        """A plot saved now; ``paper``: draws it ``width`` pixels wide for ``--paper`` (:meth:`later`)."""
        saved = save_figure(fig, self.figures_dir, name, caption, alt, self.formats)
        self.figures.append(saved)
        if self.paper:
            self._paper_copies(name, caption, fig, paper)
        return doc.FigureBlock(saved)

    def image(self, pixels, name: str, caption: str, alt: str) -> doc.FigureBlock:
        """A figure of pixels (an RGB array), saved now as PNG."""
        saved = save_image(pixels, self.figures_dir, name, caption, alt, self.formats)
        self.figures.append(saved)
        if self.paper:
            self._paper_copies(name, caption, image_figure(pixels), None)
        return doc.FigureBlock(saved)

    def later(
        self,
        draw: Callable[[], Any],
        name: str,
        caption: str,
        alt: str,
        pixels: bool = False,
        pinned: bool = False,
        companion: str | None = None,
        paper: Callable[[float], Any] | None = None,
    ) -> doc.FigureBlock:
        """A figure drawn and saved when the report's documents are written (``draw`` returns an
        aobench.report.chart.Figure, or with ``pixels`` an RGB array), on whichever core is free
        (aobench.report.parallel; ``pinned``: in this process, for figures that compute FLIP); its
        block, whose files are named now, goes in the document now. ``companion``: the name of a
        larger version ``draw`` returns beside it, as (figure, companion), saved too and linked from
        the figure's files as "full"; ``paper``: with --paper, draws the figure ``width`` pixels wide
        (PAPER_DPI) for one and two columns, where the figure scaled to the column would not do
        (docs/reports.md, "Figures for a paper")."""
        folder, formats = self.figures_dir, self.formats
        full = figure_paths(folder, companion, "svg", formats) if companion else {}

        def job() -> None:
            drawn = draw()
            if companion:
                drawn, larger = drawn
                save_figure(larger, folder, companion, caption, alt, formats)
            if pixels:
                save_image(drawn, folder, name, caption, alt, formats)
            else:
                save_figure(drawn, folder, name, caption, alt, formats)
            if self.paper:
                self._paper_copies(name, caption, image_figure(drawn) if pixels else drawn, paper)

        paths = figure_paths(folder, name, native_format(pixels), formats)
        paths.update({f"full {fmt}": path for fmt, path in full.items()})
        saved = SavedFigure(name, paths, caption, alt)
        (self._pinned if pinned else self._jobs).append(job)
        self.figures.append(saved)
        if self.paper:
            self.paper_figures += [(name, caption, size, paper_path(self.paper_dir, name, size, "pdf")) for size in COLUMNS]
        return doc.FigureBlock(saved)

    @property
    def paper_dir(self) -> Path:
        return self.out / layout.REPORT_FILES / "paper"

    def _paper_copies(self, name: str, caption: str, fig, paper: Callable[[float], Any] | None) -> None:
        """--paper: the figure as SVG and PDF at each column width (COLUMNS): drawn anew that wide by
        ``paper`` where it has one, else the figure itself scaled to the width."""
        for size, width_in in COLUMNS.items():
            drawn = paper(width_in * PAPER_DPI) if paper is not None else None
            save_paper(drawn if drawn is not None else fig, self.paper_dir, name, size, width_in)
        known = {(n, s) for n, _c, s, _p in self.paper_figures}
        self.paper_figures += [
            (name, caption, size, paper_path(self.paper_dir, name, size, "pdf")) for size in COLUMNS if (name, size) not in known
        ]

    def draw_figures(self) -> None:
        """Draw and save every figure queued by :meth:`later`. With more than one process and FLIP
        held to one thread (aobench/report/flip.py: one_thread), the figures that compute FLIP (the
        image grids, the costliest) go first in the one queue every process takes from, so their
        maps are computed on every core; otherwise they run in this process, as ``pinned`` says."""
        from aobench.report.parallel import processes, run_jobs

        jobs, pinned, self._jobs, self._pinned = self._jobs, self._pinned, [], []
        workers = processes()
        if jobs or pinned:
            self.say(f"drawing {len(jobs) + len(pinned)} figures on {workers} process(es)")
        if workers <= 1 or not pinned:
            run_jobs(jobs, pinned, workers)
            return
        from aobench.report.flip import one_thread

        with one_thread() as shared:
            if shared:
                run_jobs([*pinned, *jobs], workers=workers, first_here=True)
            else:
                run_jobs(jobs, pinned, workers)

    def plot_data(self, name: str, header: list[str], rows: list[list]) -> Path:
        self.figures_dir.mkdir(parents=True, exist_ok=True)
        path = self.figures_dir / f"{name}.csv"
        text = io.StringIO(newline="")
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(header)
        writer.writerows([[repr(v) if isinstance(v, float) else v for v in row] for row in rows])
        atomic_write(path, lambda fh: fh.write(text.getvalue().encode()))
        self.data.append(path)
        return path

    def write_documents(self, blocks: list, title: str) -> None:
        self.draw_figures()  # report.html embeds the figures
        self.say("writing report.md and report.html")
        self.out.mkdir(parents=True, exist_ok=True)
        self.markdown = self.out / layout.REPORT_MARKDOWN
        self.html = self.out / layout.REPORT_HTML
        if self.paper:
            self.paper_files = write_paper_index(self.paper_dir, self.paper_figures, self.tables)
        listing = self.listing()
        # Every file, each a link, folded: a hundred lines no reader needs to scroll past.
        blocks = [*blocks, doc.Heading(2, "Files"), doc.Details(f"{len(listing)} files beside this report", [doc.Items(listing)])]
        if not any(isinstance(b, doc.Contents) for b in blocks) and blocks and isinstance(blocks[0], doc.Heading):
            # A report that places no contents of its own (a comparison, a study) gets them under its title.
            blocks.insert(1, doc.Contents())
        _atomic_text(self.markdown, doc.to_markdown(blocks, self.out))
        _atomic_text(self.html, doc.to_html(blocks, title, self.out))

    def listing(self) -> list[doc.Link]:
        items = [
            doc.Link(self.out / layout.REPORT_MARKDOWN, "this report in Markdown"),
            doc.Link(self.out / layout.REPORT_HTML, "the same, self-contained (figures embedded)"),
        ]
        for f in self.figures:
            items += [doc.Link(p, f.alt) for p in f.paths.values()]
        items += [doc.Link(p, "the data behind the plot of the same name") for p in self.data]
        items += [doc.Link(p) for p in self.tables]
        items += [doc.Link(p, "for a paper (--paper)") for p in self.paper_files]
        return items


def _atomic_text(path: Path, text: str) -> None:
    # The runner may write a report while someone has the old one open: never a half-written file.
    atomic_write(path, lambda fh: fh.write(text.encode()))
