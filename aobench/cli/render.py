"""The ``aobench render`` verb: render one method on one view, time it as ``aobench run`` does, write the
accessibility (docs/cli.md; docs/timing.md).

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from aobench.cli.common import plugin_paths, scene_file
from aobench.definition import DEFAULT_FALLOFF, DEFAULT_RADIUS, DEFAULT_WEIGHTING, FALLOFFS, WEIGHTINGS
from aobench.errors import UserError
from aobench.timelimit import DEFAULT_TIME_LIMIT_S


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("render", help="render one method, print its times and write the accessibility")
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
    p.add_argument("--plugin-path", action="append", default=[], help="a plugin folder (repeatable)")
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
    return p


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
    from aobench.fileio import check_output_file, check_output_path
    from aobench.gbuffer.raster import warn_if_empty
    from aobench.methods import discover, registry
    from aobench.output import write_accessibility
    from aobench.scene import load_scene
    from aobench.scene.camera import MAX_RESOLUTION
    from aobench.timelimit import check_time_limit, run_with_time_limit

    out = check_output_path(args.out, "--out", thing="file")  # before its suffix: an empty one is no "."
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
    args.plugin_path = plugin_paths(args.plugin_path)
    cls = discover(args.plugin_path).get(args.method)
    given = _parse_params(args.param)
    try:
        params = cls.resolve(given, definition)
    except UserError as exc:  # name the option, as every other bad option is named
        param = getattr(exc, "param", None)
        raise UserError(f"--param {param}: {exc}" if param in given else f"--param: {exc}") from None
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
