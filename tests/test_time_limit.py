"""`--time-limit`: a method that runs past it is stopped, with one message naming it and exit code 1
(aobench/timelimit.py; docs/cli.md, "Command line"). The method is a real plugin that sleeps in Python; the
child process is killed, so where the work is stuck (Python or a GL call) does not matter."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from aobench.methods.skeleton import new_method


def _sleeper(parent: Path) -> Path:
    folder = new_method("sleeper", parent)
    with open(folder / "__init__.py", "a") as fh:
        fh.write("\n\ndef _sleep(self, frame, params):\n    import time\n    time.sleep(600)\n\n")
        fh.write("SleeperMethod.prepare = _sleep\n")
    return folder


def _aobench(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "aobench", *args], capture_output=True, text=True, timeout=timeout)


def test_check_method_stops_a_method_past_its_time_limit(tmp_path):
    name = _sleeper(tmp_path).name
    t0 = time.monotonic()
    out = _aobench("check-method", name, "--plugin-path", str(tmp_path), "--time-limit", "5")
    elapsed = time.monotonic() - t0
    assert out.returncode == 1
    assert out.stderr.strip().splitlines()[-1] == (
        f"aobench: error: method '{name}' exceeded the time limit of 5 s (--time-limit) and was stopped"
    )
    assert "Traceback" not in out.stderr
    assert elapsed < 120  # start-up, discovery and 5 s: not the 600 s the method would take


def test_render_stops_a_method_past_its_time_limit(tmp_path):
    name = _sleeper(tmp_path).name
    out_file = tmp_path / "out.npz"
    args = ("render", "groove", "--method", name, "--plugin-path", str(tmp_path), "--resolution", "16", "12")
    out = _aobench(*args, "--out", str(out_file), "--time-limit", "5")
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines()[-1] == (
        f"aobench: error: method '{name}' exceeded the time limit of 5 s (--time-limit) and was stopped"
    )
    assert not out_file.exists()


def test_render_within_its_time_limit_writes_its_image(tmp_path):
    out_file = tmp_path / "out.npz"
    args = ("render", "groove", "--method", "hbao", "--resolution", "16", "12", "--repeats", "2")
    out = _aobench(*args, "--out", str(out_file), "--time-limit", "120")
    assert out.returncode == 0, out.stderr
    assert out_file.is_file() and "median of 2 timed runs" in out.stdout


def test_check_method_within_its_time_limit_passes(tmp_path):
    new_method("quick", tmp_path)
    out = _aobench("check-method", "quick", "--plugin-path", str(tmp_path), "--time-limit", "120")
    assert out.returncode == 0, out.stderr
    assert "quick: " in out.stdout and " checks passed" in out.stdout and "FAIL" not in out.stdout


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_a_bad_time_limit_is_one_message(value, capsys):
    from aobench.cli import main

    assert main(["check-method", "hbao", "--time-limit", value]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error: --time-limit must be a finite number of seconds > 0")


def test_stress_with_a_time_limit_fails_a_hanging_methods_rows_and_runs_the_others(tmp_path):
    """stress --time-limit runs each method in its own child: the sleeper's rows read timeout (not
    sane, so exit 1), HBAO's rows are computed as without a limit."""
    import json

    name = _sleeper(tmp_path / "plugins").name
    out = tmp_path / "stress"
    args = ("stress", "--quick", "--methods", f"{name},hbao", "--stressors", "normals", "--out", str(out))
    result = _aobench(*args, "--plugin-path", str(tmp_path / "plugins"), "--time-limit", "20")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    rows = json.loads((out / "stress.json").read_text())["rows"]
    slept = [r for r in rows if r["method"] == name]
    hbao = [r for r in rows if r["method"] == "hbao"]
    assert slept and all(r["status"] == "timeout" and "exceeded the time limit of 20 s" in r["message"] for r in slept)
    assert hbao and all(r["status"] == "ok" and r["sane"] for r in hbao)
