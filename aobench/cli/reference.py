"""The ``aobench reference`` verb: path-trace (or height-field trace) the ground-truth accessibility of one
view (docs/definition.md).

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from aobench.cli.common import scene_file
from aobench.definition import (
    DEFAULT_FALLOFF,
    DEFAULT_MAX_SPP,
    DEFAULT_RADIUS,
    DEFAULT_TARGET_STDERR,
    DEFAULT_WEIGHTING,
    FALLOFFS,
    WEIGHTINGS,
)
from aobench.errors import UserError


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("reference", help="path-trace the ground-truth accessibility of a scene (Mitsuba 3)")
    p.add_argument("scene", type=Path, nargs="?", help="a scene file, or a shipped scene's name (not with --compare)")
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
    p.add_argument(
        "--border", default=None, help="heightfield only: rays leaving the screen are open (default) or clamp"
    )
    p.add_argument(
        "--verify",
        action="store_true",
        help="also trace a reference with seed + 1 and test this one against it, per pixel and image-wide; the verdict "
        "goes into the metadata",
    )
    p.add_argument(
        "--compare",
        type=Path,
        nargs=2,
        metavar=("A.npz", "B.npz"),
        default=None,
        help="instead of tracing: test two stored references against each other, as --verify does",
    )
    p.add_argument("--out", default=None, help="output .npz file (required unless --compare)")
    p.set_defaults(func=cmd_reference)
    return p


def cmd_reference(args: argparse.Namespace) -> int:
    from aobench.definition import AODefinition
    from aobench.fileio import check_output_file, check_output_path
    from aobench.reference import save_reference, trace_reference
    from aobench.scene import load_scene

    if args.compare is not None:
        from aobench.reference.verify import compare_reference_files, verdict_text

        if args.scene is not None or args.out is not None or args.verify:
            raise UserError("--compare takes two reference files, and no scene, --out or --verify")
        compared = compare_reference_files(*args.compare)
        print(f"compare: {args.compare[0]} against {args.compare[1]}: {verdict_text(compared)}")
        return 0
    if args.scene is None or args.out is None:
        raise UserError("reference needs a scene and --out (or --compare A.npz B.npz)")
    try:
        definition = AODefinition(radius=args.radius, falloff=args.falloff, weighting=args.weighting)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if not (args.target_stderr > 0):  # also refuses NaN
        raise UserError(f"--target-stderr must be > 0, got {args.target_stderr}")
    if args.max_spp < 1:
        raise UserError(f"--max-spp must be >= 1, got {args.max_spp}")
    out = check_output_path(args.out, "--out", thing="file")  # before its suffix: an empty one is no "."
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
        from aobench.reference.verify import verdict_text

        print(f"verify: seed {args.seed} against seed {args.seed + 1}: {verdict_text(verdict)}")
    return 0
