"""Shared pieces of a report's output: the folder layout and the writer that files figures and tables.

Layout of a report written to OUT (the run folder, or ``--out``)::

    OUT/report.md                        Markdown; links the files below
    OUT/report.html                      self-contained: figures embedded, no network
    OUT/report/figures/<name>.svg|png     a plot as SVG, an image grid as PNG; --formats adds png, svg, pdf
    OUT/report/figures/<name>.csv        the data behind a plot
    OUT/report/tables/<name>.csv|tex     every table: CSV (full precision) and LaTeX (booktabs)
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
from aobench.report.figures import DEFAULT_FORMATS, SavedFigure, figure_paths, native_format, save_figure, save_image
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

    def figure(self, fig, name: str, caption: str, alt: str) -> doc.FigureBlock:
        saved = save_figure(fig, self.figures_dir, name, caption, alt, self.formats)
        self.figures.append(saved)
        return doc.FigureBlock(saved)

    def image(self, pixels, name: str, caption: str, alt: str) -> doc.FigureBlock:
        """A figure of pixels (an RGB array), saved now as PNG."""
        saved = save_image(pixels, self.figures_dir, name, caption, alt, self.formats)
        self.figures.append(saved)
        return doc.FigureBlock(saved)

    def later(
        self, draw: Callable[[], Any], name: str, caption: str, alt: str, pixels: bool = False, pinned: bool = False
    ) -> doc.FigureBlock:
        """A figure drawn and saved when the report's documents are written (``draw`` returns an
        aobench.report.chart.Figure, or with ``pixels`` an RGB array), on whichever core is free
        (aobench.report.parallel; ``pinned``: in this process, for figures that compute FLIP); its
        block, whose files are named now, goes in the document now."""
        folder, formats = self.figures_dir, self.formats

        def job() -> None:
            if pixels:
                save_image(draw(), folder, name, caption, alt, formats)
            else:
                save_figure(draw(), folder, name, caption, alt, formats)

        saved = SavedFigure(name, figure_paths(folder, name, native_format(pixels), formats), caption, alt)
        (self._pinned if pinned else self._jobs).append(job)
        self.figures.append(saved)
        return doc.FigureBlock(saved)

    def draw_figures(self) -> None:
        """Draw and save every figure queued by :meth:`later`."""
        from aobench.report.parallel import processes, run_jobs

        jobs, pinned, self._jobs, self._pinned = self._jobs, self._pinned, [], []
        if jobs or pinned:
            self.say(f"drawing {len(jobs) + len(pinned)} figures on {processes()} process(es)")
        run_jobs(jobs, pinned)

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
        listing = self.listing()
        blocks = [*blocks, doc.Heading(2, "Files"), doc.Items(listing)]
        _atomic_text(self.markdown, doc.to_markdown(blocks, self.out))
        _atomic_text(self.html, doc.to_html(blocks, title, self.out))

    def listing(self) -> list[str]:
        def rel(p: Path) -> str:
            return p.relative_to(self.out).as_posix()

        items = ["report.md: this report in Markdown", "report.html: the same, self-contained (figures embedded)"]
        for f in self.figures:
            items.append(f"{', '.join(rel(p) for p in f.paths.values())}: {f.alt}")
        items += [f"{rel(p)}: the data behind the plot of the same name" for p in self.data]
        items += [f"{rel(p)}" for p in self.tables]
        return items


def _atomic_text(path: Path, text: str) -> None:
    # The runner may write a report while someone has the old one open: never a half-written file.
    atomic_write(path, lambda fh: fh.write(text.encode()))
