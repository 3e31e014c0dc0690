"""What users expect of a command line and of the Python API (docs/cli.md, "Command line", "Python API"):
--version, help on every argument, results alone on stdout, --quiet, NO_COLOR, the report and the progress
bar from aobench.run, aobench.load, and aobench.run from a script without a main guard."""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

import aobench
from aobench.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent
AOBENCH = [sys.executable, "-m", "aobench"]
# an SGR sequence that sets a colour (30-38, 40-48, 90-97, 100-107; 38/48 take 256-colour or RGB arguments)
COLOUR = re.compile(r"\x1b\[(?:[0-9]+;)*(?:3[0-8]|4[0-8]|9[0-7]|10[0-7])[;m]")
TINY = textwrap.dedent(
    """\
    name: conventions
    scenes:
      - {name: groove, resolution: [24, 18]}
    methods: [hbao, ssao]
    reference: {target_stderr: 0.02, max_spp: 64}
    timing: {warmup: 1, repeats: 1}
    output: out
    """
)


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NO_COLOR", "FORCE_COLOR", "COLUMNS")}
    return {**env, **extra}


def _aobench(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*AOBENCH, *args], cwd=cwd, env=_env(**env), capture_output=True, text=True, timeout=300, check=False
    )


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """A folder with a one-view experiment (two methods at their defaults, named by bare name)."""
    folder = tmp_path_factory.mktemp("conventions")
    (folder / "exp.yaml").write_text(TINY)
    return folder


# ---------------------------------------------------------------- the parser


def test_version_is_the_package_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    # the installed distribution's metadata (pyproject.toml), read independently of aobench.__version__
    assert capsys.readouterr().out == f"aobench {importlib.metadata.version('aobench')}\n"


def _actions(parser: argparse.ArgumentParser, path: str):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield f"{path} {name}", "(the verb)", helps.get(name)
                yield from _actions(sub, f"{path} {name}")
        yield path, "/".join(action.option_strings) or action.dest, action.help


def test_every_argument_of_every_verb_has_help():
    seen = list(_actions(build_parser(), "aobench"))
    missing = [f"{verb}: {arg}" for verb, arg, text in seen if not (text and text.strip())]
    assert not missing, missing
    verbs = {verb for verb, arg, _ in seen if arg == "(the verb)"}
    # docs/cli.md, "Command line": every verb of the table, and the schema verb
    expected = ("run", "stress", "report", "scene", "list", "new-method", "check-method", "preview", "render")
    assert {f"aobench {v}" for v in (*expected, "reference", "schema")} <= verbs


# ---------------------------------------------------------------- aobench run: stdout, stderr, --quiet


def _is_result_line(line: str) -> bool:
    """A line of `aobench run`'s results: a summary table's title or row, or the results path."""
    return bool(re.fullmatch(r"\S+/\S+ \d+x\d+\s*", line)) or line[:1] in "┏┃┡│└" or line.startswith("results: ")


def test_stdout_holds_only_results_and_the_progress_bar_is_on_stderr(tiny):
    r = _aobench(["run", "exp.yaml", "--no-report", "--progress"], tiny)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines and all(_is_result_line(line) for line in lines), r.stdout
    assert "\x1b" not in r.stdout  # no ANSI codes: stdout is a pipe here
    assert lines[-1].startswith("results: ") and Path(tiny / lines[-1].removeprefix("results: ")).is_file()
    assert {"hbao", "ssao"} <= {cell.strip() for line in lines for cell in line.split("│")}
    # the bar's final line: every task done
    assert re.search(r"done .* 3/3 ETA", r.stderr), r.stderr
    # and without --progress stderr is no terminal, so no bar at all
    r = _aobench(["run", "exp.yaml", "--no-report"], tiny)
    assert r.returncode == 0 and "ETA" not in r.stderr and "done" not in r.stderr, r.stderr


def test_quiet_prints_only_the_results_path(tiny):
    r = _aobench(["run", "exp.yaml", "--quiet", "--progress", "--no-report"], tiny)  # --quiet wins over the bar
    assert r.returncode == 0, r.stderr
    (line,) = r.stdout.splitlines()
    assert line.startswith("results: out/conventions/") and line.endswith("/results.parquet")
    assert "ETA" not in r.stderr and "done" not in r.stderr
    # an error is still said, on stderr
    r = _aobench(["run", "missing.yaml", "--quiet"], tiny)
    assert r.returncode == 1 and r.stdout == "" and r.stderr.startswith("aobench: error: ")


@pytest.mark.parametrize("no_color", [False, True])
def test_every_console_honours_no_color(monkeypatch, capsys, no_color):
    """FORCE_COLOR makes rich colour a pipe; NO_COLOR (no-color.org) takes the colour away again, from the
    tables on stdout (aobench.cli.common.console) and from the progress bar on stderr (the runner's) alike."""
    from aobench.cli.common import console as _console
    from aobench.experiment.progress import Progress

    monkeypatch.setenv("FORCE_COLOR", "1")
    monkeypatch.setenv("TERM", "xterm-256color")
    if no_color:
        monkeypatch.setenv("NO_COLOR", "1")
    else:
        monkeypatch.delenv("NO_COLOR", raising=False)
    _console().print("[red]failed[/red] [bold]row[/bold]")
    bar = Progress(2, enabled=True)
    bar.advance(1)
    bar.close()
    out, err = capsys.readouterr()
    assert "failed" in out and "ETA" in err
    assert bool(COLOUR.search(out)) is not no_color and bool(COLOUR.search(err)) is not no_color


def test_no_color_run_has_no_colour_on_either_stream(tiny):
    r = _aobench(["run", "exp.yaml", "--no-report", "--progress"], tiny, FORCE_COLOR="1", NO_COLOR="1")
    assert r.returncode == 0, r.stderr
    assert "ETA" in r.stderr and not COLOUR.search(r.stderr) and not COLOUR.search(r.stdout)


# ---------------------------------------------------------------- the Python API


def test_run_writes_the_report_when_asked_and_load_reads_the_table(tiny, capsys):
    spec = str(tiny / "exp.yaml")
    _, run_dir = aobench.run(spec)  # the API's defaults: no report; no bar, as stderr is no terminal here
    assert not (run_dir / "report.html").exists() and not (run_dir / "report.md").exists()
    assert "ETA" not in capsys.readouterr().err
    reported, reported_dir = aobench.run(spec, report=True)
    assert (reported_dir / "report.html").is_file() and (reported_dir / "report.md").is_file()
    loaded = aobench.load(reported_dir)
    pd.testing.assert_frame_equal(loaded, reported)
    assert list(loaded["method"]) == ["hbao", "ssao"] and (loaded["status"] == "ok").all()
    with pytest.raises(aobench.errors.UserError, match="no such run folder"):
        aobench.load(tiny / "nothing_here")


def test_run_from_a_script_without_a_main_guard(tiny, tmp_path):
    """The worker is its own program (python -m aobench.experiment.execute.worker), so a plain script that calls
    aobench.run at import time does not start itself again."""
    script = tmp_path / "plain_script.py"
    script.write_text(
        textwrap.dedent(
            f"""\
            import json
            import aobench

            table, run_dir = aobench.run({str(tiny / "exp.yaml")!r}, {str(tmp_path / "out")!r}, force=True)
            print(json.dumps({{"run_dir": str(run_dir), "rows": len(table), "ok": int((table.status == "ok").sum())}}))
            """
        )
    )
    r = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    (line,) = r.stdout.splitlines()  # printed once: the script ran once
    info = json.loads(line)
    assert info["rows"] == info["ok"] == 2
    run_dir = Path(info["run_dir"])
    assert run_dir.parent == tmp_path / "out" / "conventions" and (run_dir / "results.parquet").is_file()
    assert json.loads((run_dir / "manifest.json").read_text())["status"] == "complete"
