"""The `aobench` command: a thin layer over functions a script can call (one function per verb).

User errors (bad files, bad parameters, a missing GL context) print one message and exit
with code 1; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from aobench.errors import UserError

PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def shipped_scene_files(scene_dir: Path | None = None) -> list[Path]:
    """The scene files in ``scene_dir``, by default the shipped ones (aobench/catalog.py)."""
    from aobench import catalog

    return sorted((scene_dir or catalog.shipped_dir("scenes")).glob("*.yaml"))


def scene_file(ref: Path) -> Path:
    """A scene argument: a file that exists, else a shipped scene's name (README "Scene files")."""
    from aobench import catalog

    return catalog.find("scenes", ref)[0]


def _console():
    """stdout's console for tables. rich reads NO_COLOR (and FORCE_COLOR, TERM) from the environment
    itself, so nothing here may set ``color_system``, ``no_color`` or ``force_terminal``."""
    import shutil

    from rich.console import Console

    # a pipe or a file gets a wide table instead of rich's 80 columns
    return Console(highlight=False, width=shutil.get_terminal_size((160, 24)).columns)


# ---------------------------------------------------------------- verbs


def cmd_scene(args: argparse.Namespace) -> int:
    from aobench.scene import load_scene

    scene = load_scene(scene_file(args.file))
    info = scene.summary()
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    from rich.table import Table

    con = _console()
    con.print(f"[bold]{info['name']}[/bold]  {info['path']}\n{info['description']}")
    con.print(
        f"{info['triangles']} triangles, bounds {_fmt_bounds(info['bounds'])}, content {info['content_hash'][:12]}"
    )
    t = Table("object", "shape", "triangles", "normals", "bounds", title="objects")
    for o in info["objects"]:
        extra = f" ({o['dropped_degenerate']} degenerate dropped)" if o["dropped_degenerate"] else ""
        t.add_row(o["name"], o["shape"], f"{o['triangles']}{extra}", o["normals"], _fmt_bounds(o["bounds"]))
    con.print(t)
    t = Table("camera", "eye", "target", "up", "fov_y", "resolution", "near", "far", title="cameras")
    for c in info["cameras"]:
        t.add_row(
            c["name"],
            _fmt_vec(c["eye"]),
            _fmt_vec(c["target"]),
            _fmt_vec(c["up"]),
            f"{c['fov_y']:g}",
            "x".join(map(str, c["resolution"])),
            f"{c['near']:g}",
            f"{c['far']:g}",
        )
    con.print(t)
    return 0


def _fmt_vec(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _fmt_bounds(b) -> str:
    return f"{_fmt_vec(b[0])} .. {_fmt_vec(b[1])}"


def cmd_list(args: argparse.Namespace) -> int:
    from aobench import catalog
    from aobench.methods import discover
    from aobench.scene import load_scene

    reg = discover(args.plugin_path)
    scene_dir = args.scenes or catalog.shipped_dir("scenes")
    scenes = []
    for f in shipped_scene_files(scene_dir):
        try:
            s = load_scene(f)
            scenes.append(
                {
                    "name": s.name,
                    "file": str(f),
                    "triangles": s.triangle_count,
                    "cameras": [c.name for c in s.cameras],
                    "description": s.description,
                    "tags": list(s.tags),
                }
            )
        except UserError as exc:
            scenes.append({"name": f.stem, "file": str(f), "error": str(exc)})
    methods = [
        {
            "name": cls.name,
            "description": cls.description,
            "kind": cls.kind,
            "backend": cls.backend,
            "channels": list(cls.channels),
            "estimates": cls.estimates.text() if cls.kind == "method" else "a post pass (runs on a method's output)",
            "paper": cls.paper,
            "origin": reg.origins[name],
            "params": [
                {
                    "name": p.name,
                    "type": p.kind.__name__,
                    "default": p.describe_default(),
                    "range": p.describe_range(),
                    "meaning": p.meaning,
                }
                for p in cls.params
            ],
            "presets": cls.presets,
        }
        for name, cls in sorted(reg.methods.items())
    ]
    errors = [{"plugin": e.plugin, "origin": e.origin, "error": e.message} for e in reg.errors]
    if args.json:
        print(
            json.dumps(
                {"methods": methods, "broken_plugins": errors, "scene_dir": str(scene_dir), "scenes": scenes}, indent=2
            )
        )
        return 0
    from rich.table import Table

    con = _console()
    for m in methods:
        t = Table(
            "parameter",
            "type",
            "default",
            "range",
            "meaning",
            title=f"[bold]{m['name']}[/bold] ({m['backend']}; reads {', '.join(m['channels']) or 'nothing'}): "
            f"{m['description']}\nestimates {m['estimates']}" + (f"; paper: {m['paper']}" if m["paper"] else ""),
            title_justify="left",
        )
        for p in m["params"]:
            t.add_row(p["name"], p["type"], p["default"], p["range"], p["meaning"])
        con.print(t)
        for preset, values in m["presets"].items():  # README "Built-in methods", presets
            con.print(f"  preset {preset}: " + ", ".join(f"{k} {v}" for k, v in values.items()))
    if not methods:
        con.print("no methods found")
    for e in errors:
        con.print(f"[red]broken plugin[/red] {e['plugin']} ({e['origin']}): {e['error']}")
    title = f"scenes (in {scene_dir})" if args.scenes else f"shipped scenes (in {scene_dir}; run them by name)"
    t = Table("scene", "triangles", "cameras", "description", title=title, title_justify="left")
    for s in scenes:
        if "error" in s:
            t.add_row(s["name"], "-", "-", f"[red]{s['error']}[/red]")
        else:
            tags = f" [{', '.join(s['tags'])}]" if s["tags"] else ""
            t.add_row(s["name"], str(s["triangles"]), ", ".join(s["cameras"]), s["description"] + tags)
    con.print(t)
    return 0


def cmd_new_method(args: argparse.Namespace) -> int:
    from aobench.fileio import check_output_dir
    from aobench.methods.skeleton import new_method

    directory = args.dir or (Path("methods") if Path("methods").is_dir() else Path("."))
    check_output_dir(directory, "--dir")
    folder = new_method(args.name, directory)
    print(f"wrote {folder}/: __init__.py (declaration), {args.name}.frag.glsl (shader), test_{args.name}.py")
    hint = "" if folder.parent.resolve() == (PACKAGE_ROOT / "methods").resolve() else f" --plugin-path {folder.parent}"
    print(f"check it with: aobench check-method {args.name}{hint}")
    return 0


def _contract_of(name: str, plugin_paths: list[Path], vetting) -> list:
    """The plugin contract of one method (run in the time-limited child of check-method)."""
    from aobench.methods import discover, registry
    from aobench.methods.contract import check_method

    registry.adopt_vetting(vetting)
    return check_method(discover(plugin_paths).get(name))


def cmd_check_method(args: argparse.Namespace) -> int:
    from aobench.methods import discover, registry
    from aobench.timelimit import check_time_limit, run_with_time_limit

    limit = check_time_limit(args.time_limit)
    discover(args.plugin_path).get(args.name)  # an unknown or broken method is one message, here
    checks = run_with_time_limit(
        _contract_of, (args.name, args.plugin_path, registry.vetting_state()), limit, f"method {args.name!r}"
    )
    for c in checks:
        mark = "PASS" if c.passed else "FAIL"
        print(f"{mark}  {c.name}" + (f": {c.detail}" if c.detail else ""))
    failed = sum(not c.passed for c in checks)
    print(f"{args.name}: {len(checks) - failed} of {len(checks)} checks passed")
    return 1 if failed else 0


def cmd_preview(args: argparse.Namespace) -> int:
    from aobench.fileio import check_output_dir
    from aobench.preview import write_previews
    from aobench.runtime import shared_gl_context
    from aobench.scene import load_scene

    check_output_dir(args.out, "--out")
    files = [scene_file(f) for f in args.scenes] or shipped_scene_files()
    scenes = [load_scene(f) for f in files]
    written = write_previews(scenes, Path(args.out), shared_gl_context())  # one context per process: another would become current
    print(f"wrote {len(written)} previews of {len(scenes)} scenes to {args.out}")
    return 0


def cmd_reference(args: argparse.Namespace) -> int:
    from aobench.definition import AODefinition
    from aobench.fileio import check_output_file
    from aobench.reference import save_reference, trace_reference
    from aobench.scene import load_scene

    try:
        definition = AODefinition(radius=args.radius, falloff=args.falloff, weighting=args.weighting)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if not (args.target_stderr > 0):  # also refuses NaN
        raise UserError(f"--target-stderr must be > 0, got {args.target_stderr}")
    if args.max_spp < 1:
        raise UserError(f"--max-spp must be >= 1, got {args.max_spp}")
    out = Path(args.out)
    if out.suffix != ".npz":
        raise UserError(f"--out must name a .npz file, got {out}")
    check_output_file(out, "--out")
    heightfield = args.kind == "heightfield"
    if not heightfield and (args.thickness is not None or args.border is not None):
        raise UserError("--thickness and --border apply only to --kind heightfield")
    thickness = math.inf if args.thickness is None else args.thickness
    border = args.border or "open"
    if heightfield:
        from aobench.reference.heightfield import check_heightfield_args

        try:
            check_heightfield_args(thickness, border)
        except ValueError as exc:
            raise UserError(f"--thickness/--border: {exc}") from None
    scene = load_scene(scene_file(args.scene))
    camera = scene.camera(args.camera)
    tty = sys.stderr.isatty()

    def progress(passes: int, mean_stderr: float) -> None:
        if tty:
            print(f"\rpass {passes}: mean standard error {mean_stderr:.5f}", end="", file=sys.stderr, flush=True)

    sampling = {"target_stderr": args.target_stderr, "max_spp": args.max_spp, "seed": args.seed, "progress": progress}
    if heightfield:
        from aobench.gbuffer import render_gbuffer
        from aobench.reference.heightfield import trace_heightfield
        from aobench.runtime import shared_gl_context

        gbuffer = render_gbuffer(shared_gl_context(), scene, camera)

        def trace(seed: int):
            return trace_heightfield(
                gbuffer, camera, definition, thickness=thickness, border=border, **{**sampling, "seed": seed}
            )
    else:

        def trace(seed: int):
            return trace_reference(scene, camera, definition, **{**sampling, "seed": seed})

    result = trace(args.seed)
    if tty:
        print(file=sys.stderr)
    verdict = None
    if args.verify:
        from aobench.reference.verify import verify_reference

        second = trace(args.seed + 1)
        if tty:
            print(file=sys.stderr)
        verdict = {**verify_reference(result, second), "seeds": [args.seed, args.seed + 1]}
        result.extra["verify"] = verdict
    save_reference(out, result, scene)
    rate = result.rays / result.time_s / 1e6 if result.time_s > 0 else float("nan")
    print(
        f"{scene.name}/{camera.name} {camera.width}x{camera.height}: {int(result.mask.sum())} hit pixels, "
        f"{result.passes} passes x {result.spp_per_pass} spp, mean standard error {result.mean_stderr:.5f}, "
        f"{result.rays / 1e6:.1f} M rays in {result.time_s:.2f} s ({rate:.1f} M rays/s, {result.variant}) -> {out}"
    )
    if verdict is not None:
        print(
            f"verify: seed {args.seed + 1} against seed {args.seed}: {100 * verdict['accepted_fraction']:.2f}% of "
            f"{verdict['pixels']} hit pixels accept (alpha {verdict['alpha']:g}, Sidak: |z| <= "
            f"{verdict.get('z_critical', float('nan')):.2f}; {100 * verdict['min_accepted_fraction']:.2f}% needed): "
            + ("passed" if verdict["passed"] else "FAILED")
        )
    return 0


def _parse_params(items: list[str]) -> dict:
    import yaml

    from aobench.scene.loader import load_yaml

    params = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UserError(f"--param expects key=value, got {item!r}")
        try:
            # as in the YAML files: 8 -> int, 0.5 and 1e-3 -> float, on -> True, hash -> str
            params[key.strip()] = load_yaml(value)
        except yaml.YAMLError:
            params[key.strip()] = value
    return params


def _run_timing_default(name: str):
    """An experiment's default for ``timing.<name>`` (warmup, rel_ci, clock): `aobench render` times
    as `aobench run` does."""
    from aobench.experiment.plan.schema import TimingSpec

    return TimingSpec.model_fields[name].default


def _mitsuba_variant() -> str:
    from aobench.runtime import select_mitsuba_variant

    return select_mitsuba_variant()


def _render_timed(scene_path, camera, name, plugin_paths, vetting, params, definition, protocol):
    """The GL work of ``aobench render`` (run in its time-limited child): the accessibility, the
    timed loop's aobench.timing.LoopTimes, the G-buffer and the renderer's name. Timed as `aobench
    run` times a task (aobench.timing.timed_loop: warm-up, load average and calibration draw,
    adaptive repeats, the clock choose_clock picks; docs/timing.md, "Repeats"); ``protocol`` is
    (warmup, repeats, max_repeats, rel_ci, clock)."""
    from aobench.methods import discover, registry
    from aobench.methods.api import make_frame
    from aobench.runtime import create_gl_context, gl_renderer
    from aobench.scene import load_scene
    from aobench.timing import CalibrationKernel, choose_clock, timed_loop

    warmup, repeats, max_repeats, rel_ci, clock = protocol
    registry.adopt_vetting(vetting)
    cls = discover(plugin_paths).get(name)
    ctx = create_gl_context()
    gl_name = gl_renderer(ctx)
    calibration = CalibrationKernel(ctx)
    frame = make_frame(load_scene(scene_path), camera, definition, tuple(cls.channels), ctx)
    p = cls().prepare(frame, params)
    try:
        timed = timed_loop(
            ctx,
            [p],
            choose_clock(clock, cls.backend, gl_name),
            warmup=warmup,
            repeats=repeats,
            max_repeats=max_repeats,
            rel_ci=rel_ci,
            calibration=calibration,
        )
        accessibility = p.read()
    finally:
        p.release()
        frame.release()
    renderer = gl_name if cls.backend == "gl" else f"mitsuba {_mitsuba_variant()}"
    return accessibility, timed, frame.gbuffer, renderer


def cmd_render(args: argparse.Namespace) -> int:
    import dataclasses

    from aobench.definition import AODefinition
    from aobench.fileio import check_output_file
    from aobench.gbuffer.raster import warn_if_empty
    from aobench.methods import discover, registry
    from aobench.output import write_accessibility
    from aobench.scene import load_scene
    from aobench.scene.camera import MAX_RESOLUTION
    from aobench.timelimit import check_time_limit, run_with_time_limit

    out = Path(args.out)
    if out.suffix not in (".npz", ".png"):
        raise UserError(f"--out must name a .npz or .png file, got {out}")
    if args.repeats < 1:
        raise UserError(f"--repeats must be >= 1, got {args.repeats}")
    max_repeats = args.repeats if args.max_repeats is None else args.max_repeats
    if max_repeats < args.repeats:
        raise UserError(f"--max-repeats must be >= --repeats ({args.repeats}), got {max_repeats}")
    rel_ci = _run_timing_default("rel_ci") if args.rel_ci is None else args.rel_ci
    if not 0 < rel_ci <= 1:
        raise UserError(f"--rel-ci must be in (0, 1], got {rel_ci:g}")
    if args.resolution and not all(1 <= n <= MAX_RESOLUTION for n in args.resolution):
        raise UserError(f"--resolution W H must each be 1..{MAX_RESOLUTION}, got {' '.join(map(str, args.resolution))}")
    check_output_file(out, "--out")
    try:
        definition = AODefinition(radius=args.radius, falloff=args.falloff, weighting=args.weighting)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    cls = discover(args.plugin_path).get(args.method)
    params = cls.resolve(_parse_params(args.param), definition)
    scene = load_scene(scene_file(args.scene))
    camera = scene.camera(args.camera)
    if args.resolution:
        camera = dataclasses.replace(camera, resolution=tuple(args.resolution))
    limit = check_time_limit(args.time_limit)
    work = (str(scene.path), camera, args.method, args.plugin_path, registry.vetting_state(), params, definition)
    # the compiling run is the run's warm-up: `aobench run`'s default of one (timing.warmup)
    protocol = (_run_timing_default("warmup"), args.repeats, max_repeats, rel_ci, _run_timing_default("clock"))
    accessibility, timed, gbuffer, renderer = run_with_time_limit(
        _render_timed, (*work, protocol), limit, f"method {cls.name!r}"
    )
    times_ms, stats = timed.times_ms, timed.stats()
    first_ms = timed.warmup_ms[0] if timed.warmup_ms else float("nan")
    meta = {
        "method": cls.name,
        "params": params,
        "definition": definition.as_dict(),
        "scene": scene.name,
        "scene_hash": scene.content_hash,
        "camera": camera.summary(),
        "time_ms": stats["time_ms_median"],
        "time_ms_iqr": stats["time_ms_iqr"],
        "time_ms_min": stats["time_ms_min"],
        "time_ms_max": max(times_ms),
        "time_ms_ci_low": stats["time_ms_ci_low"],
        "time_ms_ci_high": stats["time_ms_ci_high"],
        "repeats": stats["repeats"],
        "times_ms": times_ms,
        "first_time_ms": first_ms,
        "gbuffer_time_ms": gbuffer.time_ms,
        "load_avg": timed.load_avg,
        "calibration_ms": timed.calibration_ms,
        "clock": timed.clock,
        "renderer": renderer,
        "backend": cls.backend,
    }
    warn_if_empty(gbuffer, scene)
    write_accessibility(out, accessibility, meta)
    shown = ", ".join(f"{k}={v}" for k, v in params.items())
    print(
        f"{cls.name} ({shown}) on {scene.name}/{camera.name} {camera.width}x{camera.height}: "
        f"{meta['time_ms']:.2f} ms median of {len(times_ms)} timed run{'s' if len(times_ms) > 1 else ''} "
        f"(IQR {meta['time_ms_iqr']:.2f} ms, min {meta['time_ms_min']:.2f} ms, max {meta['time_ms_max']:.2f} ms; "
        f"first run {first_ms:.1f} ms with compilation; median's 95% interval {meta['time_ms_ci_low']:.2f}-"
        f"{meta['time_ms_ci_high']:.2f} ms; clock {meta['clock']}, {meta['renderer']}; "
        f"load {meta['load_avg']:.2f}, calibration {meta['calibration_ms']:.1f} ms) -> {out}"
    )
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from aobench import catalog
    from aobench.experiment import run
    from aobench.results import layout

    experiment, named = catalog.find("experiments", args.experiment)
    # a shipped experiment run by name writes under the current folder, never inside the installed package
    out = Path("results") if named and args.out is None else args.out
    # the bar: --progress forces it, --no-progress and --quiet hide it, otherwise only on a terminal
    progress = False if (args.quiet or args.no_progress) else (True if args.progress else None)
    result = run(
        experiment,
        out,
        force=args.force,
        dry_run=args.dry_run,
        progress=progress,
        executor=args.executor,
        address=args.address,
    )
    if args.dry_run:
        return 0
    if not args.no_report:  # the report sits above the run: asked for here, never by the runner
        from aobench.report.cli import report_after_run

        report_after_run(result.run_dir, progress)
    if not args.quiet:
        print_summary(result.table)
        if result.replayed:  # README "A cached rerun is replayed"
            print(f"replayed: all {result.rows} rows from the store, nothing planned or run (--force recomputes)")
    print(f"results: {result.run_dir / layout.RESULTS}")
    report = result.run_dir / layout.REPORT_HTML  # written above (aobench.report.report_run)
    if not args.no_report and not args.quiet and report.is_file():
        print(f"report: {report}")
    if result.failures:
        from aobench.experiment.runner import EXIT_FAILED_ROWS

        where = "the status and error columns of results.parquet" if args.quiet else "above"
        print(f"aobench: {result.failures} of {result.rows} rows failed (see {where})", file=sys.stderr)
        return EXIT_FAILED_ROWS
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from aobench import catalog
    from aobench.report.tuning import report_tuning
    from aobench.tune import run_study

    experiment, named = catalog.find("experiments", args.experiment)
    # a shipped experiment tuned by name keeps its store and results under ./results, as `aobench run NAME`
    output = Path("results") if named else None
    result = run_study(
        experiment,
        args.method,
        budgets_ms=args.budget_ms,
        trials=args.trials,
        out=args.out,
        output=output,
        progress=not args.quiet,
    )
    report_tuning(result.out)  # the report sits above the study: asked for here, never by the study
    if not args.quiet:
        import pandas as pd
        from rich.table import Table

        t = Table("budget (ms)", "setting", "train", "test", "test / train", "time (ms)", "status", "parameters")
        for row in result.best.to_dict("records"):
            budget = "none" if pd.isna(row["budget_ms"]) else f"{row['budget_ms']:g}"
            cells = [f"{row[k]:.5g}" for k in ("train_error", "test_error", "gap", "time_ms")]
            t.add_row(budget, row["setting"], *cells, row["status"], row["params"])
        _console().print(t)
        print(f"{result.cache_hits} of {len(result.trials)} trials read from the store", file=sys.stderr)
    print(f"tune: {result.out}")
    if not args.quiet:
        print(f"report: {result.out / 'report.html'}")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from aobench.schemas import schema_text

    sys.stdout.write(schema_text(args.kind))
    return 0


def print_summary(table) -> None:
    """Per scene and method: the best setting by RMSE, its errors and time, and failures."""
    from rich.table import Table

    con = _console()
    if table.empty:
        con.print("no results")
        return
    for (scene, camera, width, height), group in table.groupby(["scene", "camera", "width", "height"], sort=False):
        t = Table(
            "method",
            "best setting",
            "rmse",
            "mae",
            "bias",
            "time ms",
            "runs",
            "failed",
            title=f"{scene}/{camera} {width}x{height}",
            title_justify="left",
        )
        for method, m in group.groupby("method", sort=False):
            ok = m[m["status"] == "ok"]
            failed = str(int((m["status"] != "ok").sum()))
            if ok.empty or "rmse" not in ok or ok["rmse"].isna().all():
                t.add_row(method, "-", "-", "-", "-", "-", str(len(m)), failed)
                continue
            best = ok.loc[ok["rmse"].idxmin()]
            settings = [json.loads(p) for p in m["params"]]
            swept = [k for k in settings[0] if len({json.dumps(s.get(k)) for s in settings}) > 1]
            setting = ", ".join(f"{k}={v}" for k, v in json.loads(best["params"]).items() if k in swept) or "default"
            t.add_row(
                method,
                setting,
                f"{best['rmse']:.4f}",
                f"{best['mae']:.4f}",
                f"{best['bias']:+.4f}",
                f"{best['time_ms_median']:.2f}",
                str(len(m)),
                failed,
            )
        con.print(t)
    failures = table[table["status"] != "ok"]
    for _, f in failures.iterrows():
        con.print(f"[red]{f['status']}[/red] {f['scene']}/{f['camera']} {f['method']} {f['params']}: {f['error']}")


# ---------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    from aobench import __version__

    parser = argparse.ArgumentParser(prog="aobench", description="Ambient occlusion benchmark suite")
    parser.add_argument("--version", action="version", version=f"aobench {__version__}", help="print the version")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB", help="what to do (aobench VERB --help)")

    p = sub.add_parser("run", help="run an experiment file: plan, render what is not cached, score, tabulate")
    p.add_argument("experiment", type=Path, help="an experiment file, or a shipped experiment's name")
    p.add_argument(
        "--out", type=Path, default=None, help="output folder (default: the file's output key; ./results for a name)"
    )
    p.add_argument("--force", action="store_true", help="recompute everything, ignoring the cache")
    p.add_argument("--dry-run", action="store_true", help="print the plan and what is cached; render nothing")
    p.add_argument("--executor", default=None, choices=("local", "ray"), help="override the file's executor")
    p.add_argument("--address", default=None, help="a Ray cluster to join (with --executor ray)")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", action="store_true", help="a progress bar on stderr even when it is no terminal")
    bar.add_argument("--no-progress", action="store_true", help="no progress bar (default: one on a terminal only)")
    p.add_argument(
        "--no-report", action="store_true", help="do not write report.md and report.html into the run folder"
    )
    p.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress bar, no summary tables: stdout holds only the results path, stderr only problems",
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "tune",
        help="tune a method's parameters on training views, scored on held-out views, under time budgets",
    )
    p.add_argument("experiment", type=Path, help="an experiment file (its tune: section), or a shipped one's name")
    p.add_argument("--method", required=True, help="the method to tune")
    p.add_argument(
        "--budget-ms", type=float, nargs="+", default=None, metavar="B", help="time budgets (override tune.budgets_ms)"
    )
    p.add_argument("--trials", type=int, default=None, help="how many trials (override tune.trials)")
    p.add_argument(
        "--out", type=Path, default=None, help="output folder (default <output>/<experiment>/tune-<method>)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="stdout holds only the output folder's path")
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("scene", help="print a scene's objects, triangle counts, bounds and cameras")
    p.add_argument("file", type=Path, help="a scene file, or a shipped scene's name")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.set_defaults(func=cmd_scene)

    p = sub.add_parser("list", help="list methods with their parameters, and the shipped scenes")
    p.add_argument("--plugin-path", action="append", default=[], type=Path, help="a plugin folder (repeatable)")
    p.add_argument("--scenes", type=Path, default=None, help="folder of scene files (default: the shipped scenes)")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("new-method", help="write a working method skeleton (wrapper, shader, test)")
    p.add_argument("name", help="the method's name (a Python identifier): the folder's and the registered name")
    p.add_argument("--dir", type=Path, default=None, help="parent folder (default: ./methods if present, else .)")
    p.set_defaults(func=cmd_new_method)

    from aobench.timelimit import DEFAULT_TIME_LIMIT_S

    p = sub.add_parser("check-method", help="run the plugin contract on a method")
    p.add_argument("name", help="a registered method's name (built-in or from a plugin folder)")
    p.add_argument("--plugin-path", action="append", default=[], type=Path, help="a plugin folder (repeatable)")
    p.add_argument(
        "--time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT_S,
        metavar="SECONDS",
        help=f"stop the contract when it runs longer (default {DEFAULT_TIME_LIMIT_S:g})",
    )
    p.set_defaults(func=cmd_check_method)

    from aobench.definition import (
        DEFAULT_FALLOFF,
        DEFAULT_MAX_SPP,
        DEFAULT_RADIUS,
        DEFAULT_TARGET_STDERR,
        DEFAULT_WEIGHTING,
        FALLOFFS,
        WEIGHTINGS,
    )

    p = sub.add_parser("reference", help="path-trace the ground-truth accessibility of a scene (Mitsuba 3)")
    p.add_argument("scene", type=Path, help="a scene file, or a shipped scene's name")
    p.add_argument("--camera", default=None, help="camera name (default: the first)")
    p.add_argument(
        "--radius", type=float, default=DEFAULT_RADIUS, help=f"AO radius R in scene units (default {DEFAULT_RADIUS:g})"
    )
    p.add_argument(
        "--falloff", default=DEFAULT_FALLOFF, help=f"one of {', '.join(FALLOFFS)} (default {DEFAULT_FALLOFF})"
    )
    p.add_argument(
        "--weighting", default=DEFAULT_WEIGHTING, help=f"one of {', '.join(WEIGHTINGS)} (default {DEFAULT_WEIGHTING})"
    )
    p.add_argument(
        "--target-stderr",
        type=float,
        default=DEFAULT_TARGET_STDERR,
        help=f"stop when the mean standard error over hit pixels is at most this (default {DEFAULT_TARGET_STDERR})",
    )
    p.add_argument(
        "--max-spp", type=int, default=DEFAULT_MAX_SPP, help=f"sample cap per pixel (default {DEFAULT_MAX_SPP})"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sample sequence's per-pixel rotation (default 0)")
    p.add_argument(
        "--kind",
        choices=("mitsuba", "heightfield"),
        default="mitsuba",
        help="mitsuba: path-traced against the scene (default); heightfield: traced against the G-buffer's depth",
    )
    p.add_argument(
        "--thickness",
        type=float,
        default=None,
        help="heightfield only: depth of each stored surface in scene units (default inf: solid behind it)",
    )
    p.add_argument("--border", default=None, help="heightfield only: rays leaving the screen are open (default) or clamp")
    p.add_argument(
        "--verify",
        action="store_true",
        help="also trace a reference with seed + 1 and z-test every hit pixel against it; the verdict goes into the metadata",
    )
    p.add_argument("--out", required=True, help="output .npz file")
    p.set_defaults(func=cmd_reference)

    p = sub.add_parser("render", help="render one method, print its times and write the accessibility")
    p.add_argument("scene", type=Path, help="a scene file, or a shipped scene's name")
    p.add_argument("--method", required=True, help="a registered method's name (aobench list)")
    p.add_argument("--camera", default=None, help="camera name (default: the first)")
    p.add_argument(
        "--resolution", type=int, nargs=2, metavar=("W", "H"), default=None, help="instead of the camera's resolution"
    )
    p.add_argument(
        "--repeats", type=int, default=1, help="timed runs after the compiling one (default 1): median and spread"
    )
    p.add_argument(
        "--max-repeats",
        type=int,
        default=None,
        metavar="N",
        help="then more runs, up to N in all, until the median's 95%% interval is within --rel-ci, as `aobench run` "
        "times (default: --repeats, no more)",
    )
    p.add_argument(
        "--rel-ci",
        type=float,
        default=None,
        metavar="F",
        help="with --max-repeats: the interval's half-width relative to the median (default: an experiment's, 0.05)",
    )
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE", help="a method parameter (repeatable)")
    p.add_argument(
        "--radius", type=float, default=DEFAULT_RADIUS, help=f"AO radius R in scene units (default {DEFAULT_RADIUS:g})"
    )
    p.add_argument(
        "--falloff", default=DEFAULT_FALLOFF, help=f"one of {', '.join(FALLOFFS)} (default {DEFAULT_FALLOFF})"
    )
    p.add_argument(
        "--weighting", default=DEFAULT_WEIGHTING, help=f"one of {', '.join(WEIGHTINGS)} (default {DEFAULT_WEIGHTING})"
    )
    p.add_argument("--plugin-path", action="append", default=[], type=Path, help="a plugin folder (repeatable)")
    p.add_argument(
        "--out", required=True, help="output .npz (arrays and metadata) or .png (8-bit grey, alpha 0 on background)"
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT_S,
        metavar="SECONDS",
        help=f"stop the method when it runs longer (default {DEFAULT_TIME_LIMIT_S:g})",
    )
    p.set_defaults(func=cmd_render)

    from aobench.stress.cli import add_parser as add_stress_parser

    add_stress_parser(sub)

    p = sub.add_parser("preview", help="write depth and normal previews (PNG) of scenes")
    p.add_argument(
        "scenes", nargs="*", type=Path, help="scene files or shipped scene names (default: every shipped scene)"
    )
    p.add_argument("--out", default="results/previews", help="output folder (default results/previews)")
    p.set_defaults(func=cmd_preview)

    from aobench.schemas import KINDS

    p = sub.add_parser("schema", help="print the JSON Schema of experiment or scene files (for editors and checkers)")
    p.add_argument("kind", choices=KINDS, help="which file format: experiment or scene")
    p.set_defaults(func=cmd_schema)

    from aobench.report.cli import add_parser as add_report_parser

    add_report_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("aobench: interrupted", file=sys.stderr)
        return 130
    except UserError as exc:
        print(f"aobench: error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_code", 1)
    except OSError as exc:
        # a full disk (or a read-only folder) met by a writer that does not go through atomic_write
        # (matplotlib's figures, say) is the environment's fault, not a bug: one message naming the file
        from aobench.fileio import write_error

        error = write_error(exc)
        if error is None:
            raise
        print(f"aobench: error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
