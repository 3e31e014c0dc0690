"""The per-path summary of a run: one row per camera path, pipeline setting and AO definition.

A path's frames are views of their own, each with its rows in results.parquet; what only the sequence
shows (flicker, the spread over a static path, the error over the frames) is summarised here from what
the workers stored (outputs, references, G-buffers), written to the run folder's ``paths.parquet``
(aobench/results; docs/metrics.md, "Per-path metrics"). The runner calls this once the rows are in.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aobench.experiment.plan import MethodJob, Plan
from aobench.temporal import flicker, is_static, temporal_std


def path_summaries(plan: Plan, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A summary row per (scene, path, resolution, pipeline, parameters, definition), frames in order,
    over the frames whose rows are ok."""
    jobs = {job.key: job for job in plan.runs}
    groups: dict[tuple, list[tuple[MethodJob, dict]]] = {}
    for row in rows:
        job = jobs.get(row["task_key"])
        if job is None or job.view.camera.path is None:
            continue
        d = job.definition
        group = (row["scene"], job.view.camera.path, row["width"], row["height"], row["method"], row["params"])
        groups.setdefault((*group, d.radius, d.falloff, d.weighting), []).append((job, row))
    return [_summary(plan, sorted(members, key=_frame)) for members in groups.values()]


def _frame(member: tuple[MethodJob, dict]) -> int:
    """A path frame's index, its order in the path."""
    frame = member[0].view.camera.frame
    if frame is None:  # the scene loader numbers every camera it makes from a path
        raise ValueError(
            f"camera {member[0].view.camera.name!r} of path {member[0].view.camera.path!r} has no frame index"
        )
    return frame


def _summary(plan: Plan, members: list[tuple[MethodJob, dict]]) -> dict[str, Any]:
    first_job, first = members[0]
    ok = [(job, row) for job, row in members if row["status"] == "ok"]
    out: dict[str, Any] = {
        "scene": first["scene"],
        "path": first_job.view.camera.path,
        "width": first["width"],
        "height": first["height"],
        "method": first["method"],
        "base_method": first["base_method"],
        "post": first["post"],
        "params": first["params"],
        "seed": first["seed"],
        "ao_radius": first["ao_radius"],
        "ao_falloff": first["ao_falloff"],
        "ao_weighting": first["ao_weighting"],
        "frames": len(members),
        "frames_ok": len(ok),
        "first_frame": first_job.view.camera.frame,
        "views": [job.view.folder for job, _ in members],
        **{k: v for k, v in first.items() if k.startswith("param_")},
    }
    rmse = [float(row["rmse"]) for _, row in ok]
    errors, depths, cameras, outputs, references = [], [], [], [], []
    for job, _ in ok:
        run = plan.store.get("run", job.key)
        ref = plan.store.get("reference", job.reference.key)
        g = plan.store.get("gbuffer", job.gbuffer.key)
        if run is None or ref is None or g is None:  # lost since the row was written: not summarised
            return {**out, "frames_ok": 0, "rmse_frames": [], "flicker_frames": []}
        a = run.arrays["accessibility"].astype(np.float64)
        scored = g.arrays["mask"] & ref.arrays["mask"]
        errors.append(np.where(scored, a - ref.arrays["accessibility"], np.nan))
        depths.append(np.where(g.arrays["mask"], g.arrays["view_depth"], np.nan))
        cameras.append(job.view.camera)
        outputs.append(np.where(g.arrays["mask"], a, np.nan))
        references.append(np.where(scored, ref.arrays["accessibility"], np.nan))
    pairs = flicker(errors, depths, cameras) if ok else []
    # the reference's own change between frames (its noise on a moving path), a floor under every
    # method's flicker: e_k - e_(k-1) holds it too
    floor = flicker(references, depths, cameras) if ok else []
    static = bool(ok) and is_static(cameras)
    out.update(
        {
            "static": static,
            "rmse_frames": rmse,
            "rmse_mean": float(np.mean(rmse)) if rmse else float("nan"),
            "rmse_worst": float(np.max(rmse)) if rmse else float("nan"),
            "worst_frame": ok[int(np.argmax(rmse))][0].view.camera.frame if rmse else None,
            "rmse_first": rmse[0] if rmse else float("nan"),
            "rmse_last": rmse[-1] if rmse else float("nan"),
            "flicker_frames": pairs,
            "flicker": float(np.nanmean(pairs)) if pairs and np.isfinite(pairs).any() else float("nan"),
            "temporal_std": temporal_std(outputs) if static else float("nan"),
            "reference_flicker": float(np.nanmean(floor)) if floor and np.isfinite(floor).any() else float("nan"),
        }
    )
    return out
