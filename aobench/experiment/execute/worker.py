"""The work of one task, done in a worker process that owns a GL context and Mitsuba.

GL and Mitsuba tasks run here, not in the runner's process, so a task that crashes the process
(a driver fault, drjit aborting) becomes a failure row and the sweep goes on. The worker runs one
task at a time: timed tasks never share the machine with other rendering. It scores each method
run itself and stores the run and its score only once scoring succeeded, so a result that cannot
be scored never enters the store.

Run as its own program (``python -m aobench.experiment.execute.worker FD STORE PLUGINS``) by the local
executor, so ``aobench.run`` works from a plain script with no ``__main__`` guard.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import statistics
import sys
import time
import traceback
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from aobench.experiment.execute.task import ReferenceOutcome, ReferenceTask, RunMeta, RunOutcome, RunTask
from aobench.experiment.store import ArtifactStore
from aobench.gbuffer import GBuffer, read_only
from aobench.timing import (
    CalibrationKernel,
    CalibrationSchedule,
    MachineQuiet,
    choose_clock,
    load_corrected,
    quiet_file,
    timed_loop,
    timing_stats,
)

if TYPE_CHECKING:
    from aobench.methods import Pass


class TaskError(Exception):
    """A task that cannot be done as asked (its reference is missing, its output is malformed)."""


def check_accessibility(accessibility: Any, shape: tuple[int, int], method: str) -> np.ndarray:
    """A method's output as the scorer needs it, or a TaskError saying what is wrong with it."""
    a = np.asarray(accessibility)
    if a.shape != shape:
        raise TaskError(f"method {method!r} returned an image of shape {a.shape}; the view is {shape} (H, W)")
    if not np.issubdtype(a.dtype, np.floating):
        raise TaskError(f"method {method!r} returned {a.dtype} values; accessibility is floating point")
    return a.astype(np.float32, copy=False)


class Worker:
    """Holds what tasks share within one process: the GL context, loaded scenes, method instances."""

    def __init__(
        self,
        store_root: str,
        plugin_paths: list[str],
        *,
        store: ArtifactStore | None = None,
        node: str = "local",
        gl_device: int | None = None,
    ) -> None:
        """``store``: the store to read and fill instead of one at ``store_root`` (the ray
        executor's private store); ``node``: the name rows give the worker's node; ``gl_device``:
        the EGL device to render on (aobench/runtime/gl.py)."""
        from aobench.gbuffer import GBufferRenderer
        from aobench.methods import discover
        from aobench.provenance import machine, machine_with_gpu
        from aobench.runtime import create_gl_context, gl_renderer

        self.store = store if store is not None else ArtifactStore(store_root)
        self.ctx = create_gl_context(device_index=gl_device)
        # where each run was rendered and timed, kept with it (rows: node, host, machine)
        self.provenance = {
            "node": node,
            "host": socket.gethostname(),
            # on a GPU also its name, driver and clocks (aobench/provenance.py gpu); on llvmpipe machine() alone
            "machine": json.dumps(machine_with_gpu(self.ctx), sort_keys=True),
        }
        self.renderer = gl_renderer(self.ctx)
        self.registry = discover([Path(p) for p in plugin_paths])
        self.gbuffer_renderer = GBufferRenderer(self.ctx)
        # the kernel read at most every CALIBRATION_INTERVAL_S, interleaved with the timed rows, and the
        # machine's quiet reading of it that the rows' load-corrected times use (docs/timing.md,
        # "Calibration and load", "Load-corrected time")
        self.calibration = CalibrationSchedule(CalibrationKernel(self.ctx))
        self.quiet = MachineQuiet(self.calibration.kernel, machine(), self.renderer, quiet_file())
        self.scenes: dict[str, Any] = {}
        self.methods: dict[str, Any] = {}

    def view(self, task: ReferenceTask | RunTask):
        from aobench.scene import load_scene

        path = task.view.scene_path
        if path not in self.scenes:
            self.scenes[path] = load_scene(path)
        scene = self.scenes[path]
        cam = scene.camera(task.view.camera)
        if task.view.resolution:
            cam = dataclasses.replace(cam, resolution=tuple(task.view.resolution))
        return scene, cam

    def run(self, task: ReferenceTask | RunTask) -> ReferenceOutcome | RunOutcome:
        t0 = time.perf_counter()
        out = self.reference(task) if isinstance(task, ReferenceTask) else self.method_run(task)
        out.task_time_s = time.perf_counter() - t0
        return out

    # ------------------------------------------------------------------ reference

    def reference(self, task: ReferenceTask) -> ReferenceOutcome:
        outcome = self.mesh_reference(task)
        if task.heightfield:  # reference work too: under the reference's time limit, not a method's
            scene, cam = self.view(task)
            self.heightfield(task.heightfield, task, self.gbuffer(task.heightfield, task, scene, cam), cam)
        return outcome

    def mesh_reference(self, task: ReferenceTask) -> ReferenceOutcome:
        from aobench.reference import trace_reference

        cached = self.store.get("reference", task.key, task.fresh_after)
        if cached is not None:
            return ReferenceOutcome(cached.metadata)
        scene, cam = self.view(task)
        r = trace_reference(
            scene,
            cam,
            task.definition,
            target_stderr=task.target_stderr,
            max_spp=task.max_spp,
            seed=task.seed,
        )
        meta = {
            "time_s": r.time_s,
            "passes": r.passes,
            "spp": r.passes * r.spp_per_pass,
            "rays": r.rays,
            "mean_stderr": r.mean_stderr,
            "variant": r.variant,
            "hit_pixels": int(r.mask.sum()),
            "certified_pixels": r.certified_pixels,  # exact: their hemisphere reaches nothing within R
            "max_offset_over_r": r.max_offset_over_r,  # the largest AO ray offset, relative to R
        }
        arrays = {"accessibility": r.accessibility, "stderr": r.stderr, "spp": r.spp, "mask": r.mask}
        self.store.put("reference", task.key, arrays, meta)
        return ReferenceOutcome(meta)

    # ------------------------------------------------------------------ method runs

    def gbuffer(self, spec, task, scene, cam) -> GBuffer:
        """The view's G-buffer from the store, or rendered and stored; ``spec`` has ``gbuffer_key`` and
        ``channels`` (a RunTask, or a height-field spec)."""
        key, channels = (
            (spec["gbuffer_key"], spec["channels"]) if isinstance(spec, dict) else (spec.gbuffer_key, spec.channels)
        )
        cached = self.store.get("gbuffer", key, task.fresh_after)
        # the key holds the channels and the G-buffer's code, so an entry lacking a channel asked for
        # (stored before the channel existed) is never its key's; read as a miss all the same
        if cached is not None and all(c in cached.arrays for c in channels):
            a = cached.arrays
            return GBuffer(
                camera=cam,
                mask=a["mask"],
                view_depth=a.get("view_depth"),
                view_normal=a.get("view_normal"),
                view_normal_geo=a.get("view_normal_geo"),
                time_ms=cached.metadata["time_ms"],
            )
        g = self.gbuffer_renderer.render(scene, cam, tuple(channels))
        arrays = {"mask": g.mask, **{c: getattr(g, c) for c in g.channels}}
        meta = {"time_ms": g.time_ms, "channels": list(g.channels), "renderer": self.renderer}
        self.store.put("gbuffer", key, arrays, meta)
        return g

    def method_run(self, task: RunTask) -> RunOutcome:
        from aobench.metrics import compute_metrics

        reference = self.store.get("reference", task.reference_key)
        if reference is None:
            raise TaskError("the view's reference is missing from the store (it failed or was removed)")
        scene, cam = self.view(task)
        g = self.gbuffer(task, task, scene, cam)
        cached = self.store.get("run", task.key, task.fresh_after)
        stage = None
        if cached is not None:
            accessibility = check_accessibility(cached.arrays.get("accessibility"), g.mask.shape, task.method)
            meta = cached.metadata
        else:
            accessibility, meta, stage = self.render(task, scene, cam, g)
        ref = reference.arrays
        if ref["accessibility"].shape != accessibility.shape:
            raise TaskError(f"the reference is {ref['accessibility'].shape}, the view {accessibility.shape}")
        mask = g.mask & ref["mask"]
        maps: dict[str, np.ndarray] = {}
        metrics = compute_metrics(
            accessibility, ref["accessibility"], ref["stderr"], mask, g.view_depth, maps, without=task.skip_metrics
        )
        metrics.update(self.definition_scores(task, accessibility, g.mask, ref))
        metrics.update(self.heightfield_scores(task, accessibility, g, cam, ref))
        metrics.update(self.split_scores(task, accessibility, scene, cam, g, ref, mask))
        # stored only now that scoring succeeded: a run that cannot be scored is never cached
        if cached is None:
            self.store.put("run", task.key, {"accessibility": accessibility}, meta)
        if stage is not None:  # post passes ran: the method's own output is kept under the stage key too
            if task.stage_key is None:
                raise TaskError(f"{task.method!r} ran post passes but the task has no key for the method's own output")
            if self.store.get("run", task.stage_key, decode=False) is None:
                self.store.put("run", task.stage_key, {"accessibility": stage[0]}, stage[1])
        # The FLIP map beside the score (float32: its mean matches the stored flip to 1e-7), so the
        # report's image grid reads it instead of computing FLIP again (docs/reports.md, "Speed").
        flip = {"flip": maps["flip"].astype(np.float32)} if "flip" in maps else None
        self.store.put("score", task.score_key, flip, {"metrics": metrics, "run": task.key})
        return RunOutcome(cast(RunMeta, meta), metrics, cache_hit=cached is not None)

    def definition_scores(self, task: RunTask, accessibility: np.ndarray, gbuffer_mask, ref) -> dict:
        """The errors against the method's own definition and after calibration (NaN where they do
        not apply; docs/metrics.md, "Scoring against the right reference")."""
        from aobench.metrics import CALIBRATED_COLUMNS, NATIVE_COLUMNS, calibrated_metrics, native_metrics

        out = dict.fromkeys((*NATIVE_COLUMNS, *CALIBRATED_COLUMNS), float("nan"))
        if task.native_reference_key:
            native = self.store.get("reference", task.native_reference_key)
            if native is None:
                raise TaskError("the reference of the method's own definition is missing (it failed or was removed)")
            out.update(
                native_metrics(accessibility, native.arrays["accessibility"], gbuffer_mask & native.arrays["mask"])
            )
        if task.calibrate:
            out.update(calibrated_metrics(accessibility, ref["accessibility"], gbuffer_mask & ref["mask"]))
        return out

    def heightfield(self, spec: dict, task, g: GBuffer, cam) -> dict[str, np.ndarray]:
        """The view's height-field reference arrays: from the store, or traced and stored (the reference
        task traces it; a run task only when the entry was lost since)."""
        from aobench.reference.heightfield import trace_heightfield

        entry = self.store.get("heightfield", spec["key"], task.fresh_after)
        if entry is not None:
            return entry.arrays
        thickness = spec["thickness"] if spec["thickness"] is not None else float("inf")
        r = trace_heightfield(
            g,
            cam,
            task.definition,
            thickness=thickness,
            border=spec["border"],
            target_stderr=spec["target_stderr"],
            max_spp=spec["max_spp"],
            seed=spec["seed"],
        )
        arrays = {"accessibility": r.accessibility, "stderr": r.stderr, "spp": r.spp, "mask": r.mask}
        meta = {"time_s": r.time_s, "passes": r.passes, "rays": r.rays, "mean_stderr": r.mean_stderr, **r.extra}
        self.store.put("heightfield", spec["key"], arrays, meta)
        return arrays

    def heightfield_scores(self, task: RunTask, accessibility: np.ndarray, g: GBuffer, cam, ref) -> dict:
        """The error decomposition against the view's height-field reference (traced here once per
        view and definition, then read from the store); NaN without one."""
        from aobench.metrics import HEIGHTFIELD_COLUMNS, heightfield_metrics

        if not task.heightfield:
            return dict.fromkeys(HEIGHTFIELD_COLUMNS, float("nan"))
        arrays = self.heightfield(task.heightfield, task, g, cam)
        mask = g.mask & ref["mask"] & arrays["mask"]
        return heightfield_metrics(accessibility, arrays["accessibility"], ref["accessibility"], mask)

    # ------------------------------------------------------------------ the converged limit

    def split_scores(self, task: RunTask, accessibility: np.ndarray, scene, cam, g: GBuffer, ref, mask) -> dict:
        """The error split against the setting's converged limit, over the pixels of ``mse`` (``mask``:
        compute_metrics'); NaN without a limit (docs/metrics.md, "The error split")."""
        from aobench.metrics import SPLIT_COLUMNS, split_metrics

        if not task.limit:
            return dict.fromkeys(SPLIT_COLUMNS, float("nan"))
        try:
            limit = self.limit(task, scene, cam, g, ref, mask)
        except Exception as exc:  # the row's own score stands: only its split is missing, and says why
            print(
                f"aobench: warning: {task.label}: the converged limit failed ({type(exc).__name__}: {exc}); "
                "its error split is NaN",
                file=sys.stderr,
            )
            return dict.fromkeys(SPLIT_COLUMNS, float("nan"))
        if limit.accessibility.shape != accessibility.shape:
            raise TaskError(f"the converged limit is {limit.accessibility.shape}, the view {accessibility.shape}")
        return split_metrics(accessibility, limit.accessibility, ref["accessibility"], mask, limit.metadata())

    def limit(self, task: RunTask, scene, cam, g: GBuffer, ref, mask):
        """The setting's converged limit: from the store, or computed here (untimed, after the run's
        timed loop: this worker runs one task at a time) and stored for every setting that shares it.
        The method's own limit climbs the ladder of aobench/experiment/execute/limit.py; a pipeline's is
        its post passes applied once to the method's own limit (docs/metrics.md, "The error split")."""
        from aobench.experiment.execute.limit import Limit
        from aobench.methods import Frame
        from aobench.methods.post import apply_post

        assert task.limit is not None
        key = task.limit["key"]
        entry = self.store.get("limit", key, task.fresh_after)
        if entry is not None:
            return Limit.from_entry(entry.arrays["accessibility"], entry.metadata)
        frame = Frame(scene, cam, g, task.definition, self.ctx, frame_index=cam.frame or 0)
        try:
            if not task.post:
                return self._method_limit(task, key, frame, g, ref, mask)
            own = self.store.get("limit", task.limit["method_key"], task.fresh_after)
            if own is not None:
                method = Limit.from_entry(own.arrays["accessibility"], own.metadata)
            else:
                method = self._method_limit(task, task.limit["method_key"], frame, g, ref, mask)
            t0 = time.perf_counter()
            image = method.accessibility
            for name, params in task.post:
                image = check_accessibility(
                    apply_post(self._instance(name), frame, params, image), g.mask.shape, task.method
                )
        finally:
            frame.release()
        limit = dataclasses.replace(method, accessibility=image)
        meta = {
            **limit.metadata(),
            "method": task.method,
            "post": [[name, params] for name, params in task.post],
            "method_limit": task.limit["method_key"],
            "time_s": time.perf_counter() - t0,
            "renderer": self.renderer,
        }
        self.store.put("limit", key, {"accessibility": image}, meta)
        return limit

    def _method_limit(self, task: RunTask, key: str, frame, g: GBuffer, ref, mask):
        """The method's own converged limit (no post passes), computed up the ladder and stored."""
        from aobench.experiment.execute.limit import converged_limit

        stderr = np.asarray(ref["stderr"], dtype=np.float64)[mask]
        noise_floor = float(np.sqrt(np.mean(stderr**2))) if stderr.size else float("nan")  # the row's noise_floor
        method = self._instance(task.method)

        def render(params: dict) -> np.ndarray:
            p = method.prepare(frame, params)
            try:
                p.execute()
                p.finish()
                return check_accessibility(p.read(), g.mask.shape, task.method)
            finally:
                p.release()

        t0 = time.perf_counter()
        limit = converged_limit(type(method), task.params, render, mask, noise_floor)
        meta = {
            **limit.metadata(),
            "method": task.method,
            "post": [],
            "time_s": time.perf_counter() - t0,
            "renderer": self.renderer,
        }
        self.store.put("limit", key, {"accessibility": limit.accessibility}, meta)
        return limit

    def history(self, task: RunTask, scene):
        """The previous frame of a temporal pipeline (its stored output, G-buffer depth and camera), or None."""
        from aobench.methods.post import History

        if task.history is None:
            return None
        previous = self.store.get("run", task.history["key"])
        if previous is None:
            raise TaskError("the previous frame's output (this frame's history) is missing: it failed or was removed")
        cam = scene.camera(task.history["camera"])
        if task.view.resolution:
            cam = dataclasses.replace(cam, resolution=tuple(task.view.resolution))
        g = self.gbuffer(task.history, task, scene, cam)
        if g.view_depth is None:  # a temporal post pass reads view_depth, so the plan's G-buffers have it
            raise TaskError(
                "the previous frame's G-buffer has no view_depth channel (the history's reprojection needs it)"
            )
        # read-only as the G-buffer is (docs/plugins.md, "Inputs are read-only"): the stored output is
        # the history of this frame and the score of the previous one
        return History(read_only(previous.arrays["accessibility"]), g.view_depth, cam)

    def _instance(self, name: str):
        cls = self.registry.get(name)
        if cls.name not in self.methods:
            self.methods[cls.name] = cls()
        return self.methods[cls.name]

    def render(self, task: RunTask, scene, cam, g: GBuffer) -> tuple[np.ndarray, dict, tuple | None]:
        """Render and time the method and its post passes: (output, metadata, the method's own
        output and metadata when there are post passes, else None)."""
        from aobench.methods import Frame

        method = self._instance(task.method)
        frame = Frame(scene, cam, g, task.definition, self.ctx, frame_index=cam.frame or 0)
        frame.history = self.history(task, scene)
        clock = choose_clock(task.clock, method.backend, self.renderer)
        t_prepare = time.perf_counter()
        p = method.prepare(frame, task.params)
        stages: list[Pass] = []
        try:
            for name, params in task.post:
                frame.source = (stages[-1] if stages else p).texture
                if frame.source is None:
                    raise TaskError(f"{task.method!r} leaves no GL texture for the post pass {name!r} to read")
                stages.append(self._instance(name).prepare(frame, params))
            prepare_ms = (time.perf_counter() - t_prepare) * 1e3
            passes = [p, *stages]
            # apart (the method, then the post passes on its output) and together (what is reported)
            timed = timed_loop(
                self.ctx,
                passes,
                clock,
                warmup=task.warmup,
                repeats=task.repeats,
                max_repeats=task.max_repeats,
                rel_ci=task.rel_ci,
                calibration=self.calibration,
                split=1,
            )
            times, method_times, post_times = timed.times_ms, timed.method_times_ms, timed.post_times_ms
            if timed.calibration_cost_ms > 0:  # a new reading: the lowest seen lowers the machine's quiet figure
                self.quiet.observe(timed.calibration_ms, timed.load_avg)
            accessibility = check_accessibility(passes[-1].read(), g.mask.shape, task.method)
            own = check_accessibility(p.read(), g.mask.shape, task.method) if stages else None
            # untimed, after the timed runs: the fetches per pixel from the fetch-counting builds and
            # the shaders' instruction count, of the pipeline and of the method alone (docs/timing.md,
            # "Counted cost")
            cost, own_cost = self._cost(method, frame, task.params, [(self._instance(n), q) for n, q in task.post])
        finally:
            for stage in (*stages, p):
                stage.release()
            frame.release()
        renderer = self.renderer if method.backend == "gl" else f"mitsuba {self._variant()}"
        common = {
            "clock": clock,
            "renderer": renderer,
            "gbuffer_time_ms": g.time_ms,
            "prepare_ms": prepare_ms,
            "load_avg": timed.load_avg,
            "calibration_ms": timed.calibration_ms,
            "calibration_age_s": timed.calibration_age_s,
            "calibration_cost_ms": timed.calibration_cost_ms,
            **self.provenance,
            **cost,
        }
        meta = {
            **timing_stats(times),
            **load_corrected(timing_stats(times), timed.calibration_ms, self.quiet.ms),
            "times_ms": times,
            "method_time_ms": statistics.median(method_times) if stages else statistics.median(times),
            "post_time_ms": statistics.median(post_times) if stages else 0.0,
            **common,
        }
        if own is None:
            return accessibility, meta, None
        own_meta = {
            **timing_stats(method_times),
            **load_corrected(timing_stats(method_times), timed.calibration_ms, self.quiet.ms),
            "times_ms": method_times,
            "method_time_ms": statistics.median(method_times),
            "post_time_ms": 0.0,
            **common,
            **own_cost,
        }
        return accessibility, meta, (own, own_meta)

    def _cost(self, method, frame, params, post=()) -> tuple[dict, dict]:
        """The counted-cost columns (aobench/cost.py COST_COLUMNS) of the pipeline (the method and its
        ``post`` passes) and of the method alone; NaN with the reason in ``cost_note`` where they
        cannot be had."""
        from aobench.cost import pipeline_cost_columns, unavailable

        if method.backend != "gl":
            none = unavailable(f"{method.name!r} runs on Mitsuba, not GL: no shader fetches to count")
            return none, none
        return pipeline_cost_columns(method, frame, params, post)

    def _variant(self) -> str:
        from aobench.runtime import select_mitsuba_variant

        return select_mitsuba_variant()


def worker_main(conn, store_root: str, plugin_paths: list[str]) -> None:
    """Answer each task with ("ok", outcome) or ("error", text) until told to stop."""
    try:
        worker = Worker(store_root, plugin_paths)
    except BaseException as exc:  # report the start-up failure (no GL, no LLVM) as the task's error
        conn.send(("error", f"worker start-up failed: {type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", worker.renderer))
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(run_safely(worker, task))


def run_safely(worker: Worker, task) -> tuple[str, Any]:
    """("ok", outcome), or ("error", text) naming the exception and where it was raised (a MethodError
    names the method and the place in its own code already: its text as it is)."""
    from aobench.errors import MethodError

    try:
        return "ok", worker.run(task)
    except (TaskError, MethodError) as exc:
        return "error", str(exc)
    except Exception as exc:
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        return "error", f"{type(exc).__name__}: {exc} (at {Path(tb.filename).name}:{tb.lineno})"


def main(argv: list[str]) -> None:
    """The worker program: ``FD`` is this end of a socket pair to the runner."""
    from multiprocessing.connection import Connection

    fd, store_root, plugin_paths = int(argv[0]), argv[1], json.loads(argv[2])
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the runner's to handle: it stops us
    os.dup2(2, 1)  # stdout holds results only: whatever a plugin prints goes to stderr
    sys.stdout = sys.stderr
    worker_main(Connection(fd), store_root, plugin_paths)


if __name__ == "__main__":
    main(sys.argv[1:])
