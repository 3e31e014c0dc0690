"""Where a result came from: the package versions, the machine and the code's commit."""

from __future__ import annotations

import os
import platform
import subprocess
from functools import cache
from pathlib import Path
from typing import Any


@cache
def versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for dist in VERSIONED:
        try:
            out[dist] = _version(metadata.distribution(dist))
        except metadata.PackageNotFoundError:
            out[dist] = "absent"
    return out


VERSIONED = ("aobench", "numpy", "moderngl", "mitsuba", "drjit", "trimesh", "scikit-image", "pandas")


def _version(dist) -> str:
    """The ``Version`` field of an installed distribution, read from its metadata's header alone (the
    core metadata specification: header fields, then a blank line, then the description).
    importlib.metadata.version parses the whole file with the e-mail parser, long description included:
    40 ms for these eight packages, in every planned run."""
    text = dist.read_text("METADATA") or dist.read_text("PKG-INFO") or ""
    for line in text.splitlines():
        if not line.strip():
            break
        if line.startswith("Version:"):
            return line[len("Version:") :].strip()
    return dist.version  # no Version in the header: the standard parser's answer


def machine() -> dict[str, Any]:
    """What a timing depends on besides the code: CPU, core count, OS."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "system": platform.system(), "python": platform.python_version()}


NVIDIA_SMI_FIELDS = (
    "name",
    "driver_version",
    "clocks.sm",
    "clocks.mem",
    "clocks.max.sm",
    "clocks.max.mem",
    "pstate",
    "power.limit",
    "temperature.gpu",
)


def gpu(ctx) -> dict[str, Any]:
    """The GPU a GL context renders on: its GL vendor, renderer and version strings, and, on NVIDIA
    where ``nvidia-smi`` is installed, each visible GPU's name, driver and clocks (MHz, current and
    maximum; read once, when the worker starts: a GPU's clocks move with its load and temperature).
    Empty on a CPU rasterizer (llvmpipe), so a CPU machine's provenance is what it was."""
    from aobench.runtime.gl import gl_renderer, is_software_renderer

    renderer = gl_renderer(ctx)
    if is_software_renderer(renderer):
        return {}
    out: dict[str, Any] = {
        "gl_vendor": str(ctx.info.get("GL_VENDOR", "unknown")),
        "gl_renderer": renderer,
        "gl_version": str(ctx.info.get("GL_VERSION", "unknown")),
    }
    boards = nvidia_smi()
    if boards:
        out["nvidia"] = boards
    return out


def nvidia_smi() -> list[dict[str, str]]:
    """Each GPU ``nvidia-smi`` lists (those in CUDA_VISIBLE_DEVICES, where it is set) with
    NVIDIA_SMI_FIELDS; empty without nvidia-smi or when it fails."""
    import shutil

    tool = shutil.which("nvidia-smi")
    if tool is None:
        return []
    command = [tool, f"--query-gpu={','.join(NVIDIA_SMI_FIELDS)}", "--format=csv,noheader,nounits"]
    visible = os.environ.get("CUDA_VISIBLE_DEVICES", "").strip()
    if visible:
        command.append(f"--id={visible}")
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return []
    if done.returncode != 0:
        return []
    rows = [[cell.strip() for cell in line.split(",")] for line in done.stdout.splitlines() if line.strip()]
    return [dict(zip(NVIDIA_SMI_FIELDS, row, strict=False)) for row in rows]


def machine_with_gpu(ctx) -> dict[str, Any]:
    """:func:`machine` and, on a GPU, the GPU (:func:`gpu`) under ``"gpu"``: what a run row's
    ``machine`` column records."""
    found = gpu(ctx)
    return {**machine(), **({"gpu": found} if found else {})}


def git_commit() -> str | None:
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def load_average() -> float:
    """The 1-minute load average (NaN where the system has none)."""
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def machine_identity() -> str:
    """What one running machine has once, whatever addresses and names its containers have: the
    kernel's boot id (``/proc/sys/kernel/random/boot_id``, random per boot and not namespaced, so
    every container and Ray node on one kernel reads the same one), else the OS's
    ``/etc/machine-id``, else the hostname. The Ray executor groups nodes into machines by it
    (docs/ray.md, "Where tasks run"): two nodes behind two IP addresses on one machine time each other."""
    for path in ("/proc/sys/kernel/random/boot_id", "/etc/machine-id"):
        try:
            text = Path(path).read_text().strip()
        except OSError:
            continue
        if text:
            return f"{Path(path).name}:{text}"
    return f"hostname:{platform.node()}"
