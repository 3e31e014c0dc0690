"""Report tables: one model, four writers (CSV, LaTeX booktabs with siunitx columns, Markdown, HTML).

A table keeps the raw values (what the CSV holds, at full precision, so a script or a test reads
back exactly the stored numbers) and the text shown in the report, the LaTeX file and the
Markdown (rounded to what a reader compares).
"""

from __future__ import annotations

import csv
import html
import io
import math
import re
from dataclasses import dataclass, field
from operator import methodcaller
from pathlib import Path
from typing import Any

from aobench.fileio import atomic_write


@dataclass(frozen=True)
class Column:
    key: str  # the CSV header and the raw value's key
    header: str  # what a reader sees
    numeric: bool = False  # right-aligned; in LaTeX an siunitx S column aligned on the decimal point
    ratio: bool = False  # a speed-up or time ratio shown as '4.2x': LaTeX sets the x as \\times


@dataclass
class Table:
    name: str  # file stem: tables/<name>.csv and .tex
    title: str
    columns: list[Column]
    raw: list[dict[str, Any]] = field(default_factory=list)
    shown: list[dict[str, str]] = field(default_factory=list)
    caption: str = ""
    # Columns only a script needs (keys, JSON parameters): in the CSV, not in the shown tables.
    hidden: set[str] = field(default_factory=set)

    @property
    def shown_columns(self) -> list[Column]:
        return [c for c in self.columns if c.key not in self.hidden]

    def add(self, raw: dict[str, Any], shown: dict[str, str] | None = None) -> None:
        """A row: its raw values and, where a column is shown differently, its text."""
        shown = shown or {}
        self.raw.append({c.key: raw.get(c.key) for c in self.columns})
        self.shown.append({c.key: shown.get(c.key, format_value(raw.get(c.key))) for c in self.columns})

    def __len__(self) -> int:
        return len(self.raw)

    # ------------------------------------------------------------------ writers

    def csv_text(self) -> str:
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow([c.key for c in self.columns])
        for row in self.raw:
            writer.writerow([_csv_value(row[c.key]) for c in self.columns])
        return out.getvalue()

    def latex_text(self) -> str:
        """A booktabs table (\\toprule, \\midrule, \\bottomrule; no vertical rules) in a table float;
        numeric columns are siunitx S columns, aligned on the decimal point, with a table-format that
        fits every number of the column (anything else in them, '-' or '8 of 8', is braced text)."""
        spec = "".join(_latex_spec(c, [row[c.key] for row in self.shown]) for c in self.shown_columns)
        label = "tab:" + "".join(ch if ch.isalnum() else "-" for ch in self.name)
        lines = [
            "% aobench report table; needs \\usepackage{booktabs} and \\usepackage{siunitx}",
            "\\begin{table}[htbp]",
            "  \\centering",
            f"  \\caption{{{latex_escape(self.title)}{'. ' + latex_escape(self.caption) if self.caption else ''}}}",
            f"  \\label{{{label}}}",
            f"  \\begin{{tabular}}{{{spec}}}",
            "    \\toprule",
            "    " + " & ".join(_latex_header(c) for c in self.shown_columns) + " \\\\",
            "    \\midrule",
        ]
        for row in self.shown:
            cells = [_latex_cell(row[c.key], c) for c in self.shown_columns]
            lines.append("    " + " & ".join(cells) + " \\\\")
        lines += ["    \\bottomrule", "  \\end{tabular}", "\\end{table}", ""]
        return "\n".join(lines)

    def markdown_text(self) -> str:
        def cell(text: str) -> str:
            return text.replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")

        lines = [
            "| " + " | ".join(cell(c.header) for c in self.shown_columns) + " |",
            "|" + "|".join("---:" if c.numeric else "---" for c in self.shown_columns) + "|",
        ]
        lines += ["| " + " | ".join(cell(row[c.key]) for c in self.shown_columns) + " |" for row in self.shown]
        return "\n".join(lines)

    def html_text(self) -> str:
        """The table in a scroll wrapper: a wide table scrolls inside it, never widens the page."""
        head = "".join(
            f"<th{' class=num' if c.numeric else ''}>{html.escape(c.header)}</th>" for c in self.shown_columns
        )
        body = "".join(
            "<tr>"
            + "".join(
                f"<td{' class=num' if c.numeric else ''}>{html.escape(row[c.key])}</td>" for c in self.shown_columns
            )
            + "</tr>"
            for row in self.shown
        )
        return f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'

    def write(self, folder: Path) -> dict[str, Path]:
        folder.mkdir(parents=True, exist_ok=True)
        paths = {"csv": folder / f"{self.name}.csv", "tex": folder / f"{self.name}.tex"}
        for kind, text in (("csv", self.csv_text()), ("tex", self.latex_text())):
            atomic_write(paths[kind], methodcaller("write", text.encode()))
        return paths


def format_value(value: Any, digits: int = 4) -> str:
    """Numbers to ``digits`` significant digits; NaN and None as '-'."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return f"{value:.{digits}g}"
    try:  # numpy scalars
        import numpy as np

        if isinstance(value, np.integer):
            return str(int(value))
        if isinstance(value, np.floating):
            return format_value(float(value), digits)
    except ImportError:  # pragma: no cover - numpy is a dependency
        pass
    return str(value)


def signed(value: Any, digits: int = 4) -> str:
    """A signed number: '+0.0123', '-0.0045' (for bias, where the sign is the finding)."""
    text = format_value(value, digits)
    if text == "0":
        return text
    return f"+{text}" if text not in ("-", "inf", "-inf") and not text.startswith("-") else text


def _csv_value(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # the shortest text that reads back as the same float
    try:
        import numpy as np

        if isinstance(value, np.floating):
            return repr(float(value))
        if isinstance(value, np.integer):
            return int(value)
    except ImportError:  # pragma: no cover
        pass
    return value


_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "<": r"\textless{}",
    ">": r"\textgreater{}",
}


def latex_escape(text: str) -> str:
    return "".join(_LATEX_SPECIAL.get(ch, ch) for ch in str(text))


# A number as format_value writes it: sign, digits, decimals, an exponent.
_NUMBER = re.compile(r"^([+-]?)(\d+)(?:\.(\d+))?(?:e([+-]?)(\d+))?$")
_RATIO = re.compile(r"(\d+(?:\.\d+)?(?:e[+-]?\d+)?)x")


def _latex_spec(column: Column, cells: list[str]) -> str:
    if not column.numeric or column.ratio:
        return "l" if not column.numeric else "r"
    numbers = [m for m in (_NUMBER.match(c) for c in cells) if m]
    if not numbers:
        return "r"
    sign = "-" if any(m.group(1) for m in numbers) else ""
    whole = max(len(m.group(2)) for m in numbers)
    decimals = max(len(m.group(3) or "") for m in numbers)
    exponent = ""
    if any(m.group(5) for m in numbers):
        exp_sign = "-" if any(m.group(4) for m in numbers if m.group(5)) else ""
        exponent = f"e{exp_sign}{max(len(m.group(5)) for m in numbers if m.group(5))}"
    return f"S[table-format={sign}{whole}.{decimals}{exponent}]" if decimals else f"S[table-format={sign}{whole}{exponent}]"


def _latex_header(column: Column) -> str:
    # siunitx reads an S column's cells as numbers: a header is text, so braced.
    text = latex_escape(column.header)
    return f"{{{text}}}" if column.numeric and not column.ratio else text


def _latex_cell(text: str, column: Column) -> str:
    if column.ratio:
        # '>= 4.2x [3.9, 4.6]' as '$\geq$ \num{4.2}$\times$ [3.9, 4.6]', as a paper prints it.
        escaped = latex_escape(text).replace(r"\textgreater{}=", r"$\geq$").replace(r"\textless{}=", r"$\leq$")
        return _RATIO.sub(lambda m: f"\\num{{{m.group(1)}}}$\\times$", escaped)
    if column.numeric:
        if _NUMBER.match(text):
            return text  # siunitx sets the minus sign and aligns the decimal point
        return f"{{{latex_escape(text)}}}"
    return latex_escape(text)
