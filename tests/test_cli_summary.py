"""What the command line prints after the work: `aobench run`'s summary picks the best setting as the report
does (the lowest error averaged over seeds, aobench/report/analysis.py), a camera path is one table, not
one per frame; `aobench list` names the shipped experiments; `aobench stress` fails when a stressor
fails, and says its warnings in one line of its own (docs/cli.md, docs/stress.md)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pandas as pd

from aobench.cli import main
from aobench.cli.run import print_summary

ROOT = Path(__file__).resolve().parent.parent


def _rows(settings: list[tuple[int, int, float]], **extra) -> pd.DataFrame:
    """Rows of one view and method: (directions, seed, rmse) each, with a mae, bias and time of their own."""
    rows = []
    for directions, seed, rmse in settings:
        rows.append(
            {
                "scene": "groove",
                "camera": "main",
                "width": 32,
                "height": 24,
                "method": "hbao",
                "status": "ok",
                "params": json.dumps({"directions": directions, "seed": seed}),
                "rmse": rmse,
                "mae": rmse / 2,
                "bias": rmse / 4,
                "time_ms_median": float(directions),
                "path": None,
                **extra,
            }
        )
    return pd.DataFrame(rows)


def _printed(capsys, table: pd.DataFrame, run_dir: Path | None = None) -> str:
    print_summary(table, run_dir)
    return capsys.readouterr().out


def test_the_best_setting_is_judged_over_seeds_not_by_one_lucky_row(capsys):
    # directions=4 has the single best row (seed 0: 0.010) but the worse mean (0.010 + 0.050) / 2 = 0.030;
    # directions=8 has the better mean (0.020 + 0.022) / 2 = 0.021, which the report shows as well
    table = _rows([(4, 0, 0.010), (4, 1, 0.050), (8, 0, 0.020), (8, 1, 0.022)])
    out = _printed(capsys, table)
    line = next(line for line in out.splitlines() if "hbao" in line)
    assert "directions=8 (2 seeds)" in line and "0.0210" in line, out
    # its mae and bias are the means over the same seeds: 0.0105 and +0.00525
    assert "0.0105" in line and "+0.0052" in line, out
    assert "seed=0" not in out


def test_a_run_with_two_seeds_prints_the_reports_pick(tmp_path, capsys):
    """A real run (HBAO, two direction counts x two seeds, on the groove at 32 x 24): the terminal's best
    setting and its RMSE are the seed-averaged ones, computed here from results.parquet with pandas."""
    path = tmp_path / "seeds.yaml"
    path.write_text(
        textwrap.dedent(
            f"""\
            name: seeds
            scenes:
              - {{name: groove, resolution: [32, 24]}}
            reference: {{target_stderr: 0.02, max_spp: 256}}
            methods:
              - name: hbao
                params: {{directions: [4, 8], seed: [0, 1]}}
            timing: {{warmup: 1, repeats: 2, max_repeats: 2}}
            output: {tmp_path / "out"}
            """
        )
    )
    assert main(["run", str(path), "--no-report"]) == 0
    out = capsys.readouterr().out
    run_dir = Path(next(line for line in out.splitlines() if line.startswith("results: "))[9:]).parent
    rows = pd.read_parquet(run_dir / "results.parquet")
    rows["directions"] = [json.loads(p)["directions"] for p in rows["params"]]
    means = rows.groupby("directions")["rmse"].mean()
    best = int(means.idxmin())
    line = next(line for line in out.splitlines() if "hbao" in line)
    assert f"directions={best} (2 seeds)" in line and f"{means[best]:.4f}" in line, out


def test_a_camera_path_is_one_table_not_one_per_frame(tmp_path, capsys):
    # four frames of one path, two settings, one seed: a table per path, its errors over the frames
    frames = []
    for k in range(4):
        for directions, rmse in ((4, 0.04 + 0.01 * k), (8, 0.02 + 0.001 * k)):
            frame = _rows([(directions, 0, rmse)])
            frame["camera"], frame["path"], frame["frame"] = f"orbit-f{k}", "orbit", k
            frames.append(frame)
    table = pd.concat(frames, ignore_index=True)
    # paths.parquet's flicker for directions=8 (the run writes one row per path and setting)
    flicker = pd.DataFrame(
        [
            {"scene": "groove", "path": "orbit", "width": 32, "height": 24, "method": "hbao", "flicker": f,
             "params": json.dumps({"directions": d, "seed": 0})}
            for d, f in ((4, 0.5), (8, 0.125))
        ]
    )  # fmt: skip
    flicker.to_parquet(tmp_path / "paths.parquet", index=False)
    out = _printed(capsys, table, tmp_path)
    assert "orbit-f" not in out  # no table per frame
    assert out.count("groove/orbit 32x24: 4 frames") == 1, out
    line = next(line for line in out.splitlines() if "hbao" in line)
    # directions=8: mean over the frames (0.020 + 0.021 + 0.022 + 0.023) / 4 = 0.0215, worst 0.023
    assert "directions=8" in line and "0.0215" in line and "0.0230" in line and "0.1250" in line, out
    assert "seeds" not in line  # frames are not seeds


def test_list_names_the_shipped_experiments(capsys):
    shipped = sorted(p.stem for p in (ROOT / "experiments").glob("*.yaml"))
    assert main(["list", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    assert [e["name"] for e in listing["experiments"]] == shipped
    assert listing["experiment_dir"] == str(ROOT / "experiments")
    smoke = next(e for e in listing["experiments"] if e["name"] == "smoke")
    assert smoke["methods"] == ["hbao", "ssao"] and "error" not in smoke  # experiments/smoke.yaml
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "shipped experiments" in out and all(name in out for name in shipped)


HALF_PLUGIN = textwrap.dedent(
    """
    import numpy as np
    from aobench.methods import Method, Pass, register_method

    class _Half(Pass):
        def __init__(self, frame):
            self.frame = frame

        def execute(self):
            pass

        def read(self):
            a = np.full(self.frame.gbuffer.mask.shape, np.nan, np.float32)
            a[self.frame.gbuffer.mask] = 0.5
            return a

    class HalfMethod(Method):
        name = "half_ao"
        description = "0.5 on every hit pixel: sane, and wrong on an open plane"
        backend = "gl"

        def prepare(self, frame, params):
            return _Half(frame)

    register_method(HalfMethod)
    """
)


def test_stress_exits_non_zero_when_a_stressor_fails(tmp_path, capsys):
    """A method that is sane (0.5 everywhere) but wrong fails the grazing stressor, whose truth on an open
    plane is 1 (docs/stress.md, "Exit codes": 3); a built-in that survives it exits 0."""
    folder = tmp_path / "plugins" / "half_ao"
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text(HALF_PLUGIN)
    argv = ["stress", "--quick", "--stressors", "grazing", "--out", str(tmp_path / "out")]
    assert main([*argv, "--methods", "half_ao", "--plugin-path", str(tmp_path / "plugins")]) == 3
    out = capsys.readouterr().out
    assert "FAIL grazing" in out and "0 not sane" in out
    assert main([*argv, "--methods", "ssao"]) == 0


def test_stress_warnings_are_one_line_of_its_own(tmp_path, capsys):
    """The radius stressor's smallest radii trace references whose ray offset is a large part of R: said
    once, in aobench's words, with no Python warning, source line or advice about the suite's own camera."""
    argv = ["stress", "--quick", "--stressors", "radius", "--methods", "ssao", "--out", str(tmp_path / "out")]
    with _no_python_warnings():
        main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("aobench: warning: stress: at the "), err
    assert "camera closer" not in err and "Warning" not in err


class _no_python_warnings:
    """Fail when a Python warning of the reference's reaches the user."""

    def __enter__(self):
        import warnings

        self._catch = warnings.catch_warnings(record=True)
        self.caught = self._catch.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc):
        self._catch.__exit__(*exc)
        from aobench.reference.integrator import RayOffsetWarning

        assert not [w for w in self.caught if issubclass(w.category, RayOffsetWarning)]
