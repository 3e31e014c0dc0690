"""The ``ray`` executor: hand the runner's tasks to a Ray cluster (docs/ray.md, "Ray").

**Joining.** ``--address`` or ``RAY_ADDRESS`` (what ``ray job submit`` and KubeRay set) joins a
running cluster with ``ray.init(address=...)`` and no resource arguments (Ray refuses them when
joining). The cluster's GCS port is probed with a socket first and the join is bounded, so an
address where nothing answers is one message within ``CONNECT_TIMEOUT_S``. With neither, a local
instance is started on this machine, and stderr says so.

**Placement.** One worker actor per machine (Ray nodes grouped by the machine identity each node
reports, aobench/provenance.py ``machine_identity``: two nodes behind two addresses on one machine,
as containers or pods have, are one machine), each reserving
every CPU of its node and one GPU where the node has one, through a placement group with
``STRICT_SPREAD`` whose bundles are pinned to their nodes (the ``ray.io/node-id`` label): nothing
else Ray schedules can land on a node that is timing. Several Ray nodes on one host time each
other: that is warned, and the host's actor takes untimed tasks (references) only, unless the
experiment says ``timing: {shared_host: allow}``, which gives every node of such a host its own
actor. Nodes that join mid-run get an actor; GL renders on the EGL device of the GPU Ray assigned
(aobench/runtime/gl.py ``egl_device_for_cuda``).

**No shared filesystem.** A task carries its scene by value (the scene file's and its mesh
files' bytes, put once in Ray's object store and written to a temporary folder on the worker), and
the plugin folders travel the same way when the actor starts. The worker fills a private store in
its node's temporary folder: the references, G-buffers and cached runs a task reads are sent from
the driver's store with it, and what the worker stores (arrays and metadata) comes back through the
object store and is written into the driver's store before the row is made. A local instance
started here, or ``AOBENCH_RAY_STORE=shared``, lets the workers use the driver's store directly
(it must then be at the same path on every node).

**Faults.** A task that raises is a failure row. An actor that dies is dropped, and replaced on its
node when the node is still alive; its task goes to a live actor and counts as a failure only when
it has now killed two actors. A task past its time limit has its actor killed (and replaced) and is
a timeout row. A lost node or a dead actor is one stderr line and an entry of the manifest's
``cluster.events`` naming the tasks that moved. The dispatch loop never sleeps: it waits on Ray's
results, bounded by the next time limit and the node poll.

**A lost head.** Ray's core ends the driver's process when the GCS has not answered for
``gcs_rpc_server_reconnect_timeout_s`` (60 s by default), before any of our code runs again. So
the node poll probes the GCS port first, and a head that refuses connections for
``HEAD_GRACE_S`` is a UserError raised from the dispatch loop: the runner marks the run folder
failed and writes the rows that finished, well within Ray's 60 s; nothing here talks to the GCS
after that (docs/ray.md, "Faults").
"""

from __future__ import annotations

import collections
import dataclasses
import io
import logging
import os
import shutil
import socket
import sys
import tarfile
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aobench.errors import UserError
from aobench.experiment.execute.task import ReferenceTask, RunTask
from aobench.experiment.store import ArtifactStore, Entry
from aobench.timelimit import WORKER_START_TIMEOUT_S as START_TIMEOUT_S

if TYPE_CHECKING:
    from aobench.experiment.execute.worker import Worker

CONNECT_TIMEOUT_S = 30.0  # joining a cluster: the socket probe and ray.init together
PROBE_TIMEOUT_S = 5.0
DEFAULT_GCS_PORT = 6379
PLACEMENT_TIMEOUT_S = 120.0  # reserving the nodes' CPUs (other Ray work may hold them)
NODE_POLL_S = 2.0  # how often the node table is read for joined and lost nodes
HEAD_GRACE_S = 8.0  # the GCS refusing connections this long is a lost head (Ray's core gives up at 60 s)
MACHINE_TIMEOUT_S = 30.0  # a node's machine identity (a task on that node): else its address stands in
PIPELINE = 2  # tasks handed to an actor at once (run one after another): hides Ray's round trip
DEATHS_TO_FAIL = 2  # a task that kills this many actors is a failure row
STORE_ENV = "AOBENCH_RAY_STORE"  # "shared": the workers use the driver's store directly
# kept in the object store for the run: read by many tasks (a converged limit: by every setting that shares it)
SHIPPED_KINDS = ("reference", "gbuffer", "heightfield", "limit")


# ---------------------------------------------------------------- joining the cluster


def _gcs_endpoint(address: str) -> tuple[str, int] | None:
    """The host and port to probe for ``address``; None for ``auto`` (Ray finds it)."""
    if address == "auto":
        return None
    bare = address.removeprefix("ray://")
    host, _, port = bare.rpartition(":") if ":" in bare else (bare, "", "")
    try:
        return host or bare, int(port) if port else DEFAULT_GCS_PORT
    except ValueError:
        raise UserError(f"Ray address {address!r}: expected HOST:PORT (the head's GCS port, 6379 by default)") from None


def _answers(endpoint: tuple[str, int], timeout: float = 1.0) -> bool:
    """Whether something accepts a TCP connection at ``endpoint``."""
    try:
        socket.create_connection(endpoint, timeout=timeout).close()
    except OSError:
        return False
    return True


def connect(ray, address: str | None, where: str, quiet: bool = False) -> bool:
    """Join the cluster at ``address`` (True) or start a local instance (False). ``quiet``: Ray's own
    log lines at ERROR and above only (``ray.init(logging_level=...)``, its Python logger), and no
    line of ours about starting a local instance; else Ray's default, INFO (docs/ray.md, "Which
    cluster"). Its C++ core's lines are left alone: they go to the session's log files, but for a
    fatal one."""
    level = logging.ERROR if quiet else logging.INFO
    if address is None:
        if not quiet:
            print(
                "aobench: ray: no --address and no RAY_ADDRESS: starting a local Ray instance on this machine",
                file=sys.stderr,
            )
        ray.init(
            address="local",
            num_cpus=os.cpu_count(),
            include_dashboard=False,
            log_to_driver=False,
            logging_level=level,
        )
        return False
    if address.startswith(("http://", "https://")):
        raise UserError(
            f"{where} {address!r} is a dashboard (job submission) address; aobench joins the cluster's "
            "GCS address, HEAD_HOST:6379"
        )
    t0 = time.monotonic()
    endpoint = _gcs_endpoint(address)
    if endpoint is not None:
        try:
            socket.create_connection(endpoint, timeout=PROBE_TIMEOUT_S).close()
        except OSError as exc:
            raise UserError(
                f"no Ray cluster answers at {address} ({where}): {exc.strerror or exc}; start one with "
                "`ray start --head` or give the head's address"
            ) from None
    outcome: dict[str, BaseException | None] = {}

    def join() -> None:
        try:
            ray.init(address=address, log_to_driver=False, logging_level=level)
            outcome["error"] = None
        except BaseException as exc:  # reported below, in the caller's thread
            outcome["error"] = exc

    thread = threading.Thread(target=join, daemon=True)
    thread.start()
    thread.join(max(1.0, CONNECT_TIMEOUT_S - (time.monotonic() - t0)))
    if "error" not in outcome:
        raise UserError(
            f"the Ray cluster at {address} ({where}) did not accept the connection within {CONNECT_TIMEOUT_S:g} s"
        )
    error = outcome["error"]
    if error is not None:
        raise UserError(
            f"cannot join the Ray cluster at {address} ({where}): {type(error).__name__}: {error}"
        ) from None
    return True


# ---------------------------------------------------------------- what travels by value


def scene_files(scene_path: str) -> tuple[str, str, dict[str, bytes]]:
    """(digest, the scene file's relative path, {relative path: bytes}) of a scene file and the mesh
    files it names by a relative path, relative to their deepest common folder, so that the copy
    resolves its meshes as the original does. A mesh named by an absolute path must exist at that
    path on every node."""
    import hashlib

    from aobench.scene import parse_yaml
    from aobench.scene.schema import MeshFile, SceneFile

    path = Path(os.path.abspath(scene_path))
    spec, raw = parse_yaml(path, SceneFile)
    meshes = [
        Path(os.path.normpath(path.parent / o.path))
        for o in spec.objects
        if isinstance(o, MeshFile) and not os.path.isabs(o.path)
    ]
    root = Path(os.path.commonpath([str(path.parent), *(str(m.parent) for m in meshes)]))
    files = {str(m.relative_to(root)): m.read_bytes() for m in meshes}
    files[str(path.relative_to(root))] = raw
    digest = hashlib.sha256()
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    return digest.hexdigest(), str(path.relative_to(root)), files


def plugin_archive(folders: list[str]) -> list[tuple[str, bytes]]:
    """Each plugin folder (or folder of plugin folders) as (its name, a tar of its files)."""
    out = []
    for folder in folders:
        buffer = io.BytesIO()
        with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
            tar.add(folder, arcname=Path(folder).name, filter=lambda t: None if "__pycache__" in t.name else t)
        out.append((Path(folder).name, buffer.getvalue()))
    return out


class PrivateStore(ArtifactStore):
    """A worker's own store on its node: the entries the driver sent for the current task are read
    first; what the worker stores is kept for the driver (``taken``), and the references and
    G-buffers also on disk here, since later tasks on this node read them."""

    def __init__(self, root: str | Path) -> None:
        super().__init__(root)
        self.sent: dict[tuple[str, str], Entry] = {}
        self.taken: list[tuple[str, str, dict | None, dict]] = []

    def get(
        self, kind: str, key: str, fresh_after: float | None = None, decode: bool = True, known: str | None = None
    ) -> Entry | None:
        """An entry sent for this task or stored by it (already in memory: ``decode`` and ``known`` have
        nothing to skip, and the driver chose it under the task's ``fresh_after``), else this node's
        store's, as :meth:`ArtifactStore.get`."""
        entry = self.sent.get((kind, key))
        return entry if entry is not None else super().get(kind, key, fresh_after, decode, known)

    def put(self, kind: str, key: str, arrays, metadata: dict) -> Path:
        self.taken.append((kind, key, arrays, metadata))
        if kind in SHIPPED_KINDS:
            return super().put(kind, key, arrays, metadata)
        self.sent[(kind, key)] = Entry(metadata, dict(arrays or {}), None)  # read back within this task
        return self._base(kind, key)


# ---------------------------------------------------------------- the actor


def _machine_of_node() -> str:
    """Run on a node (a Ray task pinned there): that machine's identity."""
    from aobench.provenance import machine_identity

    return machine_identity()


class _RayWorker:
    """The actor: a Worker with its own scratch folder on its node."""

    def __init__(self, node: str, cpus: int, store_root: str | None, plugins: list[tuple[str, bytes]]) -> None:
        from aobench.methods.registry import PLUGIN_PATH_ENV

        # Ray sets OMP_NUM_THREADS for an actor from its CPUs; this actor is the node's only aobench
        # worker, one task at a time, so OpenMP code (FLIP) gets the CPUs it reserved, as under the
        # local executor. Set before any OpenMP runtime starts.
        os.environ["OMP_NUM_THREADS"] = str(max(1, cpus))
        os.environ.pop(PLUGIN_PATH_ENV, None)  # the driver's plugin folders come by value
        self.node = node
        self.scratch = Path(tempfile.mkdtemp(prefix="aobench-ray-"))
        self.store_root = store_root
        self.plugins = plugins
        self.worker: Worker | None = None  # set by a successful start(), which the driver awaits before run()
        self.private: PrivateStore | None = None

    def start(self) -> dict[str, Any]:
        """Create the Worker; what it is, or {"error": text}."""
        import ray

        from aobench import __version__
        from aobench.experiment.execute.worker import Worker
        from aobench.provenance import versions
        from aobench.runtime.gl import egl_device_for_cuda

        try:
            plugin_paths = []
            for i, (name, data) in enumerate(self.plugins):
                target = self.scratch / "plugins" / str(i)
                with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
                    tar.extractall(target, filter="data")
                plugin_paths.append(str(target / name))
            gpus = ray.get_gpu_ids()
            # Ray sets CUDA_VISIBLE_DEVICES to the GPU it assigned, which is then this process's
            # CUDA device 0: render GL there too
            device = egl_device_for_cuda(0) if gpus else None
            if self.store_root is None:
                self.private = PrivateStore(self.scratch / "store")
                store: ArtifactStore = self.private
            else:
                store = ArtifactStore(self.store_root)
            worker = Worker(str(store.root), plugin_paths, store=store, node=self.node, gl_device=device)
        except Exception as exc:
            return {"error": f"worker start-up failed on {socket.gethostname()}: {type(exc).__name__}: {exc}"}
        self.worker = worker
        return {
            "renderer": worker.renderer,
            "host": socket.gethostname(),
            "gpus": [str(g) for g in gpus],
            "egl_device": device,
            "aobench": __version__,
            "versions": versions(),
            "store_root": str(store.root),
        }

    def run(self, task, scene, sent: dict) -> tuple[str, Any, list]:
        """("ok", outcome, the entries stored) or ("error", text, [])."""
        import ray

        from aobench.experiment.execute.worker import run_safely

        digest, relative, files = ray.get(scene) if isinstance(scene, ray.ObjectRef) else scene
        folder = self.scratch / "scenes" / digest
        if not (folder / relative).is_file():  # the scene file last: present means complete
            for name, data in sorted(files.items(), key=lambda item: item[0] == relative):
                (folder / name).parent.mkdir(parents=True, exist_ok=True)
                (folder / name).write_bytes(data)
        task = dataclasses.replace(task, view=dataclasses.replace(task.view, scene_path=str(folder / relative)))
        worker = self.worker
        if worker is None:  # the driver hands tasks only to actors whose start() answered without an error
            raise RuntimeError(f"the Ray worker on {socket.gethostname()} was given a task before it started")
        if self.private is None:
            return (*run_safely(worker, task), [])
        keys = list(sent)
        self.private.sent = dict(zip(keys, ray.get([sent[k] for k in keys]), strict=True))
        self.private.taken = []
        status, result = run_safely(worker, task)
        taken, self.private.taken, self.private.sent = self.private.taken, [], {}
        return status, result, taken if status == "ok" else []

    def close(self) -> None:
        shutil.rmtree(self.scratch, ignore_errors=True)


# ---------------------------------------------------------------- the executor


@dataclasses.dataclass(eq=False)
class _Slot:
    """One actor's place: a node, its bundle, the actor and the tasks handed to it."""

    node: str
    host: str
    port: int  # its raylet's, probed when its actor dies: a node that refuses is lost
    machine: str  # aobench/provenance.py machine_identity, as the node reported it
    cpus: int
    gpus: int
    timed: bool  # may take timed tasks (not on a shared host, unless allowed)
    group: Any  # the placement group
    bundle: int
    actor: Any = None
    starting: Any = None  # the start() call in flight
    started_at: float = 0.0
    ready: bool = False
    queue: collections.deque = dataclasses.field(default_factory=collections.deque)  # [ref, item, deadline]


@dataclasses.dataclass(eq=False)
class _Item:
    job: Any
    task: Any
    deaths: list[str] = dataclasses.field(default_factory=list)  # the nodes whose actor died running it


class RayExecutor:
    name = "ray"

    def __init__(
        self,
        store_root: str,
        plugin_paths: list[str],
        address: str | None = None,
        shared_host: str = "refuse",
        quiet: bool = False,
    ) -> None:
        try:
            import ray
        except ImportError:
            raise UserError("the ray executor needs Ray: pip install 'aobench[ray]'") from None
        from aobench.methods.registry import PLUGIN_PATH_ENV
        from aobench.provenance import versions

        self.ray = ray
        self.started_here = False
        self.closed = False
        joined = True
        if not ray.is_initialized():
            where = "--address" if address else "RAY_ADDRESS"
            address = address or os.environ.get("RAY_ADDRESS") or None
            joined = connect(ray, address, where, quiet)
            self.started_here = True
        try:  # the head's GCS, probed for a lost head (module docstring)
            gcs_host, _, gcs_port = ray.get_runtime_context().gcs_address.rpartition(":")
            self.gcs: tuple[str, int] | None = (gcs_host, int(gcs_port))
        except (AttributeError, ValueError, TypeError):  # Ray Client (ray://) gives none: not probed
            self.gcs = None
        self.head_lost = False
        self.store = ArtifactStore(store_root)
        shared = os.environ.get(STORE_ENV, "") == "shared" or not joined
        self.store_root = store_root if shared else None
        folders = [*plugin_paths, *(p for p in os.environ.get(PLUGIN_PATH_ENV, "").split(os.pathsep) if p)]
        self.plugins = ray.put(plugin_archive(folders))
        self.shared_host = shared_host
        self.versions = versions()
        self.slots: list[_Slot] = []
        self.groups: list[Any] = []  # every placement group made, removed on close
        self.refused: set[str] = set()  # nodes whose worker could not start: not tried again
        self.scenes: dict[str, Any] = {}  # scene path: its files in the object store
        self.sent: dict[tuple[str, str], Any] = {}  # (kind, key): the entry in the object store
        self.machines: dict[str, str] = {}  # node id: its machine identity
        self.cluster: dict[str, Any] = {"store": "shared" if shared else "private", "nodes": [], "events": []}
        self.last_poll = 0.0
        try:
            self._place(self._alive_nodes(), initial=True)
            self._start_all()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------ nodes and placement

    def _alive_nodes(self) -> list[dict]:
        self._check_head()
        return [n for n in self.ray.nodes() if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) >= 1]

    def _check_head(self) -> None:
        """Raise a UserError when the head's GCS has refused connections for ``HEAD_GRACE_S``: every
        call to the GCS would block until Ray's core ends this process (module docstring, "A lost head")."""
        if self.head_lost:
            raise UserError("the Ray cluster's head was lost")
        t0 = time.monotonic()
        while self.gcs is not None and not _answers(self.gcs):
            if time.monotonic() - t0 >= HEAD_GRACE_S:
                self.head_lost = True
                self._event("head lost", None, [])
                raise UserError(
                    f"lost the Ray cluster's head: its GCS at {':'.join(map(str, self.gcs))} has not answered for "
                    f"{HEAD_GRACE_S:g} s; the rows that finished are kept (a rerun computes only the rest)"
                )
            time.sleep(0.5)

    def _machines(self, nodes: list[dict]) -> dict[str, str]:
        """Each node's machine identity, asked of the node once (a task pinned to it); a node that does
        not answer within ``MACHINE_TIMEOUT_S`` is taken to be the machine at its address. A cluster of
        one node has nothing to group: it is not asked (that task would start a Ray worker process,
        part of Ray's fixed cost, docs/ray.md "What Ray costs") until another node joins."""
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        if len(nodes) == 1 and nodes[0]["NodeID"] not in self.machines:
            return {nodes[0]["NodeID"]: f"node:{nodes[0]['NodeID']}"}  # not kept: asked when a second node joins

        probe = self.ray.remote(num_cpus=0, max_retries=0)(_machine_of_node)
        asked = {
            probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)).remote(): n
            for n in nodes
            if n["NodeID"] not in self.machines
        }
        ready, _ = self.ray.wait(list(asked), num_returns=len(asked), timeout=MACHINE_TIMEOUT_S) if asked else ([], [])
        for ref, n in asked.items():
            try:
                self.machines[n["NodeID"]] = self.ray.get(ref) if ref in ready else f"address:{n['NodeManagerAddress']}"
            except self.ray.exceptions.RayError:
                self.machines[n["NodeID"]] = f"address:{n['NodeManagerAddress']}"
        return {n["NodeID"]: self.machines[n["NodeID"]] for n in nodes}

    def _event(self, event: str, slot: _Slot | None, moved: list[_Item]) -> None:
        """Record a fault in the manifest's ``cluster.events`` (docs/ray.md, "Faults") and say it on
        stderr: when, which node, and the tasks that go to other actors."""
        self.cluster["events"].append(
            {
                "at": time.time(),
                "event": event,
                "node": slot.node if slot else None,
                "host": slot.host if slot else None,
                "moved": [i.task.label for i in moved],
            }
        )
        if slot is None:
            return
        what = f"{len(moved)} task{'s' if len(moved) != 1 else ''} go to other actors" if moved else "no task moved"
        print(
            f"aobench: ray: {event}: node {slot.host} ({slot.node[:12]}); {what}"
            + (f" ({', '.join(i.task.label for i in moved[:5])}{', ...' if len(moved) > 5 else ''})" if moved else ""),
            file=sys.stderr,
        )

    def _place(self, nodes: list[dict], initial: bool) -> None:
        """Reserve the nodes of hosts (or, on shared hosts when allowed, nodes) that have no actor. A
        node whose raylet refuses connections is left out: the node table lists a killed node as alive
        until Ray's health checks fail, and a bundle pinned there would never be placed."""
        from ray.util.placement_group import NODE_ID_LABEL_KEY, placement_group

        taken = {s.node for s in self.slots}
        nodes = [n for n in nodes if n["NodeID"] in taken or _answers((n["NodeManagerAddress"], n["NodeManagerPort"]))]
        machines = self._machines(nodes)
        for slot in self.slots:  # a lone first node's identity is known once a second node joins
            slot.machine = machines.get(slot.node, slot.machine)
        by_host: dict[str, list[dict]] = collections.defaultdict(list)
        for n in nodes:
            by_host[machines[n["NodeID"]]].append(n)
        taken_nodes = {s.node for s in self.slots}
        taken_hosts = {s.machine for s in self.slots}
        chosen: list[tuple[dict, bool]] = []
        for machine, members in sorted(by_host.items()):
            shared = len(members) > 1
            host = " and ".join(sorted({n["NodeManagerAddress"] for n in members}))
            if shared and initial:
                print(
                    f"aobench: ray: warning: the machine at {host} runs {len(members)} Ray nodes, which time each other; "
                    + (
                        "timing there anyway (timing.shared_host: allow)"
                        if self.shared_host == "allow"
                        else "it takes untimed tasks only (set timing: {shared_host: allow} to time there)"
                    ),
                    file=sys.stderr,
                )
            if shared and self.shared_host == "allow":
                chosen += [(n, True) for n in members if n["NodeID"] not in taken_nodes]
            elif machine not in taken_hosts:
                chosen.append((max(members, key=lambda n: n["Resources"]["CPU"]), not shared))
        chosen = [(n, timed) for n, timed in chosen if n["NodeID"] not in self.refused]
        if initial and not any(timed for _, timed in chosen):
            raise UserError(
                "every host of the Ray cluster runs several Ray nodes, which time each other; run one Ray "
                "node per host, or set timing: {shared_host: allow} in the experiment to time there anyway"
            )
        for n in nodes:
            self._record(
                n["NodeID"],
                host=n["NodeManagerAddress"],
                hostname=n.get("NodeManagerHostname"),
                machine=machines[n["NodeID"]],
                cpus=int(n["Resources"]["CPU"]),
                gpus=int(n["Resources"].get("GPU", 0)),
            )
        for n, timed in chosen:
            self._record(n["NodeID"], actor=True, timed=timed, since=time.time())
        if not chosen:
            return
        bundles = [
            {"CPU": n["Resources"]["CPU"], **({"GPU": 1} if n["Resources"].get("GPU", 0) >= 1 else {})}
            for n, _ in chosen
        ]
        group = placement_group(
            bundles,
            strategy="STRICT_SPREAD",
            bundle_label_selector=[{NODE_ID_LABEL_KEY: n["NodeID"]} for n, _ in chosen],
        )
        self.groups.append(group)
        if initial:
            ready, _ = self.ray.wait([group.ready()], timeout=PLACEMENT_TIMEOUT_S)
            if not ready:
                want = ", ".join(
                    f"{b['CPU']:g} CPUs on {n['NodeManagerAddress']}" for b, (n, _) in zip(bundles, chosen, strict=True)
                )
                raise UserError(
                    f"could not reserve the Ray nodes within {PLACEMENT_TIMEOUT_S:g} s ({want}): other Ray work holds them"
                )
        for i, (n, timed) in enumerate(chosen):
            slot = _Slot(
                n["NodeID"],
                n["NodeManagerAddress"],
                int(n["NodeManagerPort"]),
                machines[n["NodeID"]],
                int(n["Resources"]["CPU"]),
                1 if n["Resources"].get("GPU", 0) >= 1 else 0,
                timed,
                group,
                i,
            )
            self.slots.append(slot)
            self._spawn(slot)

    def _spawn(self, slot: _Slot) -> None:
        from ray.util.scheduling_strategies import PlacementGroupSchedulingStrategy

        actor = self.ray.remote(_RayWorker).options(
            num_cpus=slot.cpus,
            num_gpus=slot.gpus,
            max_restarts=0,
            max_task_retries=0,
            scheduling_strategy=PlacementGroupSchedulingStrategy(slot.group, placement_group_bundle_index=slot.bundle),
        )
        slot.actor = actor.remote(slot.node, slot.cpus, self.store_root, self.plugins)
        slot.starting = slot.actor.start.remote()
        slot.started_at = time.monotonic()
        slot.ready = False

    def _start_all(self) -> None:
        """Wait for the first actors: a worker that cannot start is one message, as the local one's."""
        errors = []
        for slot in list(self.slots):
            ready, _ = self.ray.wait(
                [slot.starting], timeout=max(0.0, START_TIMEOUT_S - (time.monotonic() - slot.started_at))
            )
            error = self._started(slot, ready[0] if ready else None)
            if error:
                errors.append(error)
        if not any(s.ready and s.timed for s in self.slots):
            raise UserError("; ".join(errors) or "no Ray worker started")

    def _started(self, slot: _Slot, ref) -> str | None:
        """Take an actor's start() answer (None: it never came); the error, if it is not usable."""
        info: dict[str, Any]
        if ref is None:
            info = {"error": f"the Ray worker on {slot.host} did not start within {START_TIMEOUT_S:g} s"}
        else:
            try:
                info = self.ray.get(ref)
            except self.ray.exceptions.RayError as exc:
                info = {"error": f"the Ray worker on {slot.host} died while starting ({type(exc).__name__})"}
        slot.starting = None
        if "error" not in info and info["versions"] != self.versions:
            differ = {k: (v, info["versions"].get(k)) for k, v in self.versions.items() if info["versions"].get(k) != v}
            info = {"error": f"node {slot.host} has other package versions than this driver (here, there: {differ})"}
        if "error" in info:
            print(f"aobench: ray: warning: {info['error']}; node {slot.host} is not used", file=sys.stderr)
            self._drop(slot, refuse=True)
            return info["error"]
        slot.ready = True
        self._record(
            slot.node,
            hostname=info["host"],
            **{k: info[k] for k in ("renderer", "aobench", "egl_device", "store_root")},
        )
        return None

    def _record(self, node: str, **fields) -> None:
        """Update the manifest's record of a node (docs/ray.md, "Ray": the manifest's ``cluster``)."""
        for record in self.cluster["nodes"]:
            if record["node"] == node:
                record.update(fields)
                return
        self.cluster["nodes"].append({"node": node, "actor": False, **fields})

    def _drop(self, slot: _Slot, refuse: bool = False) -> None:
        if slot.actor is not None and not self.head_lost:
            self.ray.kill(slot.actor, no_restart=True)
        if slot in self.slots:
            self.slots.remove(slot)
        if refuse:
            self.refused.add(slot.node)
        self._record(slot.node, actor=False, until=time.time())

    def _poll_nodes(self, pending: collections.deque) -> None:
        """Drop the actors of nodes that died (their tasks go back, uncounted); place joined nodes."""
        if time.monotonic() - self.last_poll < NODE_POLL_S:
            return
        self.last_poll = time.monotonic()
        alive = self._alive_nodes()
        ids = {n["NodeID"] for n in alive}
        for slot in [s for s in self.slots if s.node not in ids]:
            moved = [entry[1] for entry in slot.queue]
            self._event("node lost", slot, moved)
            pending.extendleft(reversed(moved))
            slot.queue.clear()
            self._drop(slot, refuse=True)  # not placed again, though the node table may list it a while
            self._record(slot.node, alive=False, lost_at=time.time())
        self._place(alive, initial=False)

    # ------------------------------------------------------------ shipping

    def _scene(self, path: str):
        if path not in self.scenes:
            self.scenes[path] = self.ray.put(scene_files(path))
        return self.scenes[path]

    def _sent(self, task) -> dict:
        """The driver's store entries the task reads, by value (private stores only)."""
        if self.store_root is not None:
            return {}
        hf = task.heightfield
        wanted: list[tuple[str, str | None]]
        if isinstance(task, RunTask):
            history = task.history  # a temporal frame's history
            wanted = [
                ("reference", task.reference_key),
                ("reference", task.native_reference_key),
                ("gbuffer", task.gbuffer_key),
                ("heightfield", hf["key"] if hf else None),
                ("limit", task.limit["key"] if task.limit else None),
                ("run", task.key),
                ("run", history["key"] if history else None),
                ("gbuffer", history["gbuffer_key"] if history else None),
            ]
        else:  # a reference task: what the driver has of it and of the height field traced with it
            wanted = [
                ("reference", task.key),
                ("gbuffer", hf["gbuffer_key"] if hf else None),
                ("heightfield", hf["key"] if hf else None),
            ]
        out = {}
        for kind, key in wanted:
            if key is None:
                continue
            ref = self.sent.get((kind, key))
            if ref is None:
                entry = self.store.get(kind, key, task.fresh_after)
                if entry is None:
                    continue
                ref = self.ray.put(Entry(entry.metadata, entry.arrays, None))
                if kind in SHIPPED_KINDS:
                    self.sent[(kind, key)] = ref
            out[(kind, key)] = ref
        return out

    def _take(self, entries: list) -> None:
        """Write what a worker stored into the driver's store."""
        for kind, key, arrays, metadata in entries:
            self.store.put(kind, key, arrays, metadata)
            self.sent.pop((kind, key), None)

    # ------------------------------------------------------------ dispatch

    def map(self, items):
        """Dispatch ``(job, task)`` pairs to the actors; yield ``(job, status, result)`` as each finishes.

        Each actor gets up to ``PIPELINE`` tasks at once: it still runs them one after another (so
        timings are not distorted), but the next task is already waiting when one finishes. A task's
        time limit runs from when it reaches the head of its actor's queue.
        """
        ray = self.ray
        pending: collections.deque[_Item] = collections.deque(_Item(job, task) for job, task in items)
        while pending or any(s.queue for s in self.slots):
            self._poll_nodes(pending)
            now = time.monotonic()
            for slot in self.slots:
                while slot.ready and len(slot.queue) < PIPELINE:
                    item = next((i for i in pending if slot.timed or isinstance(i.task, ReferenceTask)), None)
                    if item is None:
                        break
                    pending.remove(item)
                    ref = slot.actor.run.remote(
                        item.task, self._scene(item.task.view.scene_path), self._sent(item.task)
                    )
                    slot.queue.append([ref, item, None])
                if slot.queue and slot.queue[0][2] is None:
                    slot.queue[0][2] = now + slot.queue[0][1].task.time_limit_s
            if pending and not any(s.timed or not isinstance(i.task, RunTask) for s in self.slots for i in pending):
                raise UserError(
                    "no Ray worker is left that can take the remaining tasks (every node was lost or refused)"
                )
            waits = {entry[0]: (slot, entry) for slot in self.slots for entry in slot.queue}
            waits.update({slot.starting: (slot, None) for slot in self.slots if slot.starting is not None})
            deadlines = [s.queue[0][2] for s in self.slots if s.queue]
            deadlines += [s.started_at + START_TIMEOUT_S for s in self.slots if s.starting is not None]
            timeout = min([NODE_POLL_S, *(d - time.monotonic() for d in deadlines)])
            ready, _ = ray.wait(list(waits), num_returns=1, timeout=max(0.0, timeout)) if waits else ([], [])
            if ready:
                slot, entry = waits[ready[0]]
                if entry is None:
                    self._started(slot, ready[0])
                    continue
                outcome = self._finished(slot, entry, pending)
                if outcome is not None:
                    yield outcome
                continue
            yield from self._expire(pending)

    def _finished(self, slot: _Slot, entry: list, pending: collections.deque):
        ray = self.ray
        ref, item, _ = entry
        was_running = entry is slot.queue[0]
        slot.queue.remove(entry)
        if slot.queue and slot.queue[0][2] is None:
            slot.queue[0][2] = time.monotonic() + slot.queue[0][1].task.time_limit_s
        try:
            status, result, entries = ray.get(ref)
        except ray.exceptions.RayTaskError as exc:  # the actor's own code raised: the task failed
            return item.job, "failed", f"the Ray worker raised {type(exc.cause).__name__}: {exc.cause}"
        except ray.exceptions.RayError as exc:  # the actor (or its node) died
            if was_running:
                item.deaths.append(slot.host)
            failed = len(item.deaths) >= DEATHS_TO_FAIL
            # a task that never ran, or has not yet killed two actors, goes to a live actor, uncounted
            self._lost(slot, pending, first=None if failed else item)
            if failed:
                return (
                    item.job,
                    "failed",
                    f"the Ray worker died during the task ({type(exc).__name__}) on {len(item.deaths)} actors "
                    f"({', '.join(item.deaths)})",
                )
            return None
        if status == "ok":
            self._take(entries)
            return item.job, "ok", result
        return item.job, "failed", result

    def _lost(self, slot: _Slot, pending: collections.deque, first: _Item | None = None, said: bool = True) -> None:
        """An actor died (or was stopped, ``said`` False: a time limit, which its row tells): ``first``
        and the tasks queued behind it go back to the head of ``pending``, uncounted. It is replaced when
        its node is alive (its raylet answers and the node table has it), else dropped; either is an
        event (:meth:`_event`), a lost node always."""
        moved = ([first] if first is not None else []) + [e[1] for e in slot.queue]
        pending.extendleft(reversed(moved))
        slot.queue.clear()
        if slot not in self.slots:
            return
        raylet = _answers((slot.host, slot.port))
        self._check_head()  # a lost head ends the run here: what follows waits on the GCS
        if raylet and slot.node in {n["NodeID"] for n in self._alive_nodes()}:
            if said:
                self._event("actor died", slot, moved)
            self.ray.kill(slot.actor, no_restart=True)
            self._spawn(slot)
        else:
            self._event("node lost", slot, moved)
            self._drop(slot, refuse=True)  # not placed again, though the node table may list it a while
            self._record(slot.node, alive=False, lost_at=time.time())

    def _expire(self, pending: collections.deque):
        now = time.monotonic()
        for slot in list(self.slots):
            if slot.starting is not None and slot.started_at + START_TIMEOUT_S <= now:
                self._started(slot, None)
            elif slot.queue and slot.queue[0][2] <= now:
                _ref, item, _ = slot.queue.popleft()
                limit = item.task.time_limit_s
                self._lost(slot, pending, said=False)  # the actor is stopped and replaced; the task is abandoned
                yield item.job, "timeout", f"exceeded the task time limit of {limit:g} s; the Ray worker was stopped"

    def close(self) -> None:
        """Stop the actors, free the nodes and leave a local instance started here; once (a second call
        would have Ray start a local instance again: its API calls start one when none is connected)."""
        if self.closed:
            return
        self.closed = True
        ray = self.ray
        if self.head_lost:  # every call below waits on the GCS (module docstring, "A lost head")
            self.slots, self.groups = [], []
            return
        actors = [s.actor for s in self.slots if s.actor is not None]
        try:
            ray.wait([a.close.remote() for a in actors], num_returns=len(actors), timeout=5)
        except Exception:  # an actor that is gone has nothing to clean
            pass
        for actor in actors:
            ray.kill(actor, no_restart=True)
        from ray.util.placement_group import remove_placement_group

        for group in self.groups:
            remove_placement_group(group)
        self.slots, self.groups = [], []
        if self.started_here:
            ray.shutdown()
