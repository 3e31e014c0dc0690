"""The work of one task, done in a worker process that owns a GL context and Mitsuba.

GL and Mitsuba tasks run here, not in the runner's process, so a task that crashes the process
(a driver fault, drjit aborting) becomes a failure row and the sweep goes on. The worker runs one
task at a time: timed tasks never share the machine with other rendering.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from aobench.definition import AODefinition
from aobench.experiment.store import ArtifactStore, content_key
from aobench.gbuffer import GBuffer


def choose_clock(requested: str, backend: str, renderer: str) -> str:
    """BRIEF section 8: GL timer queries on a real GPU; on a software rasterizer (llvmpipe) they do
    not measure draws, so the wall clock around ctx.finish(); Mitsuba work is timed by the wall clock."""
    if backend != "gl":
        return "wall"
    if requested != "auto":
        return requested
    software = any(name in renderer.lower() for name in ("llvmpipe", "softpipe", "swrast"))
    return "wall_finish" if software else "gl_query"


def timing_stats(times_ms: list[float]) -> dict[str, float]:
    q = statistics.quantiles(times_ms, n=4, method="inclusive") if len(times_ms) > 1 else [times_ms[0]] * 3
    return {"time_ms_median": statistics.median(times_ms), "time_ms_iqr": q[2] - q[0], "time_ms_min": min(times_ms)}


def score_key(run_key: str, reference_key: str) -> str:
    from aobench.experiment.plan import code_hash

    return content_key("score", run_key, reference_key, code_hash("metrics.py"))


def compute_score(
    store: ArtifactStore,
    run_key: str,
    reference_key: str,
    accessibility: np.ndarray,
    gbuffer_mask: np.ndarray,
    view_depth: np.ndarray | None,
) -> dict | None:
    """Metrics of a run against its reference (None when the reference is missing), cached in the store."""
    from aobench.metrics import compute_metrics

    key = score_key(run_key, reference_key)
    if store.has("score", key):
        return store.metadata("score", key)["metrics"]
    if not store.has("reference", reference_key):
        return None
    ref = store.arrays("reference", reference_key)
    mask = gbuffer_mask & ref["mask"]
    metrics = compute_metrics(accessibility, ref["accessibility"], ref["stderr"], mask, view_depth)
    store.put("score", key, None, {"metrics": metrics})
    return metrics


class Worker:
    """Holds what tasks share within one process: the GL context, loaded scenes, method instances."""

    def __init__(self, store_root: str, plugin_paths: list[str]) -> None:
        from aobench.gbuffer import GBufferRenderer
        from aobench.methods import discover
        from aobench.runtime import create_gl_context, gl_renderer

        self.store = ArtifactStore(store_root)
        self.ctx = create_gl_context()
        self.renderer = gl_renderer(self.ctx)
        self.registry = discover([Path(p) for p in plugin_paths])
        self.gbuffer_renderer = GBufferRenderer(self.ctx)
        self.scenes: dict[str, Any] = {}
        self.methods: dict[str, Any] = {}

    def view(self, task: dict):
        from aobench.scene import load_scene

        path = task["scene_path"]
        if path not in self.scenes:
            self.scenes[path] = load_scene(path)
        scene = self.scenes[path]
        cam = scene.camera(task["camera"])
        if task.get("resolution"):
            cam = dataclasses.replace(cam, resolution=tuple(task["resolution"]))
        return scene, cam

    def run(self, task: dict) -> dict:
        t0 = time.perf_counter()
        out = self.reference(task) if task["kind"] == "reference" else self.method_run(task)
        out["task_time_s"] = time.perf_counter() - t0
        return out

    # ------------------------------------------------------------------ reference

    def reference(self, task: dict) -> dict:
        from aobench.reference import trace_reference

        scene, cam = self.view(task)
        r = trace_reference(
            scene,
            cam,
            AODefinition(**task["definition"]),
            target_stderr=task["target_stderr"],
            max_spp=task["max_spp"],
            seed=task["seed"],
        )
        meta = {
            "time_s": r.time_s,
            "passes": r.passes,
            "spp": r.passes * r.spp_per_pass,
            "rays": r.rays,
            "mean_stderr": r.mean_stderr,
            "variant": r.variant,
            "hit_pixels": int(r.mask.sum()),
        }
        arrays = {"accessibility": r.accessibility, "stderr": r.stderr, "spp": r.spp, "mask": r.mask}
        self._preview(task["key"], "reference", r.accessibility)
        self.store.put("reference", task["key"], arrays, meta)
        return meta

    # ------------------------------------------------------------------ method runs

    def gbuffer(self, task: dict, scene, cam) -> GBuffer:
        key = task["gbuffer_key"]
        if self.store.has("gbuffer", key):
            a = self.store.arrays("gbuffer", key)
            meta = self.store.metadata("gbuffer", key)
            return GBuffer(
                camera=cam,
                mask=a["mask"],
                view_depth=a.get("view_depth"),
                view_normal=a.get("view_normal"),
                time_ms=meta["time_ms"],
            )
        g = self.gbuffer_renderer.render(scene, cam, tuple(task["channels"]))
        arrays = {"mask": g.mask, **{c: getattr(g, c) for c in g.channels}}
        self.store.put(
            "gbuffer", key, arrays, {"time_ms": g.time_ms, "channels": list(g.channels), "renderer": self.renderer}
        )
        return g

    def method_run(self, task: dict) -> dict:
        from aobench.methods import Frame

        scene, cam = self.view(task)
        cls = self.registry.get(task["method"])
        if cls.name not in self.methods:
            self.methods[cls.name] = cls()
        method = self.methods[cls.name]
        g = self.gbuffer(task, scene, cam)
        definition = AODefinition(**task["definition"])
        frame = Frame(scene, cam, g, definition, self.ctx)
        timing = task["timing"]
        clock = choose_clock(timing["clock"], cls.backend, self.renderer)
        t_prepare = time.perf_counter()
        p = method.prepare(frame, task["params"])
        prepare_ms = (time.perf_counter() - t_prepare) * 1e3
        try:
            for _ in range(timing["warmup"]):
                p.execute()
                p.finish()
            times = [self._timed(p, clock) for _ in range(timing["repeats"])]
            accessibility = p.read()
        finally:
            p.release()
            frame.release()
        renderer = self.renderer if cls.backend == "gl" else f"mitsuba {self._variant()}"
        meta = {
            **timing_stats(times),
            "times_ms": times,
            "clock": clock,
            "renderer": renderer,
            "gbuffer_time_ms": g.time_ms,
            "prepare_ms": prepare_ms,
        }
        self._preview(task["key"], "run", accessibility)
        self.store.put("run", task["key"], {"accessibility": accessibility}, meta)
        metrics = compute_score(self.store, task["key"], task["reference_key"], accessibility, g.mask, g.view_depth)
        return {**meta, "metrics": metrics}

    def _timed(self, p, clock: str) -> float:
        if clock == "gl_query":
            query = self.ctx.query(time=True)
            with query:
                p.execute()
            p.finish()
            return query.elapsed / 1e6
        t0 = time.perf_counter()
        p.execute()
        p.finish()
        return (time.perf_counter() - t0) * 1e3

    def _variant(self) -> str:
        from aobench.runtime import select_mitsuba_variant

        return select_mitsuba_variant()

    def _preview(self, key: str, kind: str, accessibility: np.ndarray) -> None:
        from aobench.output import write_accessibility

        write_accessibility(self.store.array_path(kind, key).with_suffix(".png"), accessibility, {})


def worker_main(conn, store_root: str, plugin_paths: list[str]) -> None:
    """The worker process: answer each task with ("ok", result) or ("error", text)."""
    try:
        worker = Worker(store_root, plugin_paths)
    except BaseException as exc:  # report the start-up failure (no GL, no LLVM) as the task's error
        conn.send(("error", f"worker start-up failed: {type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", worker.renderer))
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        conn.send(run_safely(worker, task))


def run_safely(worker: Worker, task: dict) -> tuple[str, Any]:
    """("ok", result), or ("error", text) naming the exception and where it was raised."""
    try:
        return "ok", worker.run(task)
    except Exception as exc:
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        return "error", f"{type(exc).__name__}: {exc} (at {Path(tb.filename).name}:{tb.lineno})"
