"""The ray executor's worker side without a cluster: the private store a worker fills on a node with
no shared filesystem reads as the artifact store does (the worker asks it for entries with
``decode=False``, as for the method's own output under a post pass), and the actor refuses a task
before it has a worker (docs/ray.md).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from aobench.definition import AODefinition
from aobench.experiment.execute.ray_executor import PrivateStore
from aobench.experiment.execute.task import ReferenceTask, ViewSpec
from aobench.experiment.store import ArtifactStore, Entry

RUN_KEY, STAGE_KEY, REF_KEY = "a1" * 32, "b2" * 32, "c3" * 32


def _arrays() -> dict[str, np.ndarray]:
    accessibility = np.linspace(0.0, 1.0, 12, dtype=np.float32).reshape(3, 4)
    return {"accessibility": accessibility, "mask": np.ones((3, 4), bool)}


def test_a_private_store_takes_every_argument_of_the_artifact_stores_get(tmp_path):
    """What a task stores is read back within the task under any of get's arguments; the worker's check
    for a post pass's stage output (``get("run", stage_key, decode=False)``) is a plain miss, then a hit."""
    store = PrivateStore(tmp_path / "store")
    assert store.get("run", STAGE_KEY, decode=False) is None
    store.put("run", STAGE_KEY, {"accessibility": _arrays()["accessibility"]}, {"method": "hbao"})
    for kwargs in ({}, {"decode": False}, {"decode": False, "known": "0" * 64}, {"fresh_after": 0.0}):
        entry = store.get("run", STAGE_KEY, **kwargs)
        assert entry is not None, kwargs
        assert np.array_equal(entry.arrays["accessibility"], _arrays()["accessibility"])
    assert [(kind, key) for kind, key, _, _ in store.taken] == [("run", STAGE_KEY)]  # kept for the driver

    sent = Entry({"method": "hbao"}, {"accessibility": _arrays()["accessibility"]}, None)
    store.sent[("run", RUN_KEY)] = sent  # what the driver sent with the task
    assert store.get("run", RUN_KEY, decode=False, known="0" * 64) is sent


def test_a_private_stores_entries_on_disk_read_as_the_artifact_stores_do(tmp_path):
    """A shipped kind (a reference) goes to the node's disk: ``decode=False`` gives its checked bytes and
    no arrays, ``known`` its digest, exactly as an ArtifactStore over the same folder does."""
    store = PrivateStore(tmp_path / "store")
    store.put("reference", REF_KEY, _arrays(), {"spp": 64})
    full = store.get("reference", REF_KEY)
    assert full is not None and np.array_equal(full.arrays["mask"], _arrays()["mask"])
    raw = store.get("reference", REF_KEY, decode=False, known=full.digest)
    plain = ArtifactStore(tmp_path / "store").get("reference", REF_KEY, decode=False, known=full.digest)
    assert raw is not None and plain is not None
    assert raw.arrays == {} and raw.npz == full.npz == plain.npz and raw.digest == full.digest == plain.digest
    assert store.get("reference", REF_KEY, fresh_after=float("inf"), decode=False) is None  # stale: a miss


def test_the_ray_actor_refuses_a_task_before_its_worker_started(tmp_path, monkeypatch):
    """run() on an actor whose start() never made a worker is an error that says so, not a task run on None."""
    pytest.importorskip("ray", reason="the ray extra is installed by make test")
    from aobench.experiment.execute.ray_executor import _RayWorker
    from aobench.methods.registry import PLUGIN_PATH_ENV

    # the actor sets these for its own process; the test's environment gets them back
    monkeypatch.setenv("OMP_NUM_THREADS", os.environ.get("OMP_NUM_THREADS", "1"))
    monkeypatch.delenv(PLUGIN_PATH_ENV, raising=False)
    actor = _RayWorker("node", 1, None, [])
    try:
        task = ReferenceTask(ViewSpec("scene.yaml", "main", None), REF_KEY, AODefinition(), 0.02, 64, 0, 60.0)
        scene = ("digest", "scene.yaml", {"scene.yaml": b"name: s\n"})
        with pytest.raises(RuntimeError, match="before it started"):
            actor.run(task, scene, {})
    finally:
        actor.close()
