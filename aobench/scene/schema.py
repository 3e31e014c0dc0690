"""The scene file format (YAML), validated with pydantic: unknown keys are errors.

Documented in docs/scenes.md, section "Scene files". The loader turns a validated
:class:`SceneFile` into world-space meshes and cameras (:mod:`aobench.scene.loader`).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator
from pydantic_core import PydanticCustomError

from aobench.errors import UserError
from aobench.fileio import check_name
from aobench.scene.camera import MAX_RESOLUTION

Vec3 = tuple[float, float, float]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
FiniteVec3 = tuple[Finite, Finite, Finite]


def _name(what: str):
    """A scene or camera name becomes part of output file and folder names, so it follows the run
    folder's rule (docs/experiments.md, "The run folder"): letters, digits, ``_ . -``, not ``.`` or ``..``."""

    def check(value: str) -> str:
        try:
            return check_name(value, what)
        except UserError as exc:
            raise ValueError(str(exc)) from None

    return AfterValidator(check)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Transform(_Strict):
    """Applied in this order: scale, rotate (degrees about x, then y, then z), translate."""

    scale: Positive | tuple[Positive, Positive, Positive] = 1.0
    rotate: FiniteVec3 = (0.0, 0.0, 0.0)
    translate: FiniteVec3 = (0.0, 0.0, 0.0)


class _Object(_Strict):
    name: str | None = None
    normals: Literal["face", "vertex"] = "face"
    transform: Transform = Transform()


class PlaneShape(_Object):
    shape: Literal["plane"]
    size: tuple[Positive, Positive] = (10.0, 10.0)


class BoxShape(_Object):
    shape: Literal["box"]
    size: tuple[Positive, Positive, Positive] = (1.0, 1.0, 1.0)


class SphereShape(_Object):
    shape: Literal["sphere"]
    radius: Positive = 1.0
    subdivisions: Annotated[int, Field(ge=0, le=7)] = 4


class CylinderShape(_Object):
    shape: Literal["cylinder"]
    radius: Positive = 0.5
    height: Positive = 1.0
    sections: Annotated[int, Field(ge=3, le=4096)] = 64


class DomeShape(_Object):
    shape: Literal["dome"]
    radius: Positive = 1.0
    sections: Annotated[int, Field(ge=3, le=4096)] = 64
    rings: Annotated[int, Field(ge=1, le=4096)] = 32


class GrooveShape(_Object):
    shape: Literal["groove"]
    opening_deg: Annotated[float, Field(gt=0, lt=180)] = 90.0
    width: Positive = 1.0
    length: Positive = 4.0


class StairsShape(_Object):
    shape: Literal["stairs"]
    steps: Annotated[int, Field(ge=1, le=1000)] = 4
    step_height: Positive = 0.25
    step_depth: Positive = 0.5
    width: Positive = 2.0


class HeightfieldShape(_Object):
    shape: Literal["heightfield"]
    size: tuple[Positive, Positive] = (10.0, 10.0)
    cells: Annotated[int, Field(ge=1, le=2048)] = 128  # grid cells per side
    amplitude: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 1.0  # heights within +-amplitude
    frequency: Annotated[float, Field(gt=0, le=1024, allow_inf_nan=False)] = 2.0  # noise cells across the first octave
    octaves: Annotated[int, Field(ge=1, le=16)] = 5
    gain: Annotated[float, Field(gt=0, le=1)] = 0.5  # amplitude of each octave relative to the one before
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0


class QuadsShape(_Object):
    shape: Literal["quads"]
    count: Annotated[int, Field(ge=1, le=1_000_000)] = 500
    region: tuple[Positive, Positive, Positive] = (4.0, 4.0, 4.0)  # the box the centres lie in
    size: tuple[Positive, Positive] = (0.1, 0.3)  # side lengths: min, max
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0

    @field_validator("size")
    @classmethod
    def _ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if v[0] > v[1]:
            raise ValueError(f"size is [min, max]: {v[0]} > {v[1]}")
        return v


class ColonnadeShape(_Object):
    shape: Literal["colonnade"]
    count: Annotated[int, Field(ge=1, le=1000)] = 5
    spacing: Positive = 3.0  # between pillar axes, along z
    height: Positive = 5.0  # foot of the plinth to the top of the capital
    radius: Positive = 0.25  # of the shaft
    block: tuple[Positive, Positive] = (0.8, 0.3)  # plinth and capital: side, height
    beam: tuple[Positive, Positive] = (0.5, 0.5)  # the architrave on the capitals: width, height
    sections: Annotated[int, Field(ge=3, le=4096)] = 32

    @model_validator(mode="after")
    def _room_for_a_shaft(self) -> ColonnadeShape:
        if self.height <= 2 * self.block[1]:
            raise ValueError(f"height ({self.height}) must exceed the plinth and the capital (2 x {self.block[1]})")
        return self


class MeshFile(_Object):
    shape: Literal["mesh"]
    path: str  # relative to the scene file


SceneObject = Annotated[
    PlaneShape
    | BoxShape
    | SphereShape
    | CylinderShape
    | DomeShape
    | GrooveShape
    | StairsShape
    | HeightfieldShape
    | QuadsShape
    | ColonnadeShape
    | MeshFile,
    Field(discriminator="shape"),
]


class PathKey(_Strict):
    """One key of a camera path: where the camera is and what it looks at."""

    eye: FiniteVec3
    target: FiniteVec3


class PathSpec(_Strict):
    """A camera path (docs/scenes.md, "Scene files: camera paths"): ``frames`` frames through the keys, the first
    frame at the first key and the last at the last; one key is a static path."""

    keys: Annotated[list[PathKey], Field(min_length=1)]
    frames: Annotated[int, Field(ge=1, le=100_000)]
    interpolation: Literal["linear", "catmull_rom"] = "linear"


class OrbitSpec(_Strict):
    """A circle around ``centre`` at ``height`` above it, looking at it: frame k at ``start_deg`` +
    ``degrees`` * k / ``frames`` (so 360 degrees closes the loop without repeating a frame)."""

    centre: FiniteVec3
    radius: Positive
    height: Finite = 0.0
    degrees: Finite = 360.0
    start_deg: Finite = 0.0
    frames: Annotated[int, Field(ge=1, le=100_000)]


class CameraSpec(_Strict):
    name: Annotated[str, _name("camera name")]
    # a moving camera: path or orbit (docs/scenes.md, "Scene files: camera paths"); a fixed one: eye and target
    path: PathSpec | None = None
    orbit: OrbitSpec | None = None
    eye: Annotated[Vec3 | None, Field(validate_default=True)] = None
    target: Annotated[Vec3 | None, Field(validate_default=True)] = None
    up: Vec3 = (0.0, 1.0, 0.0)
    fov_y: Annotated[float, Field(gt=0, lt=180)] = 45.0
    resolution: tuple[Annotated[int, Field(ge=1, le=MAX_RESOLUTION)], Annotated[int, Field(ge=1, le=MAX_RESOLUTION)]]
    near: Positive = 0.1
    far: Positive = 100.0

    @field_validator("eye", "target", "up")
    @classmethod
    def _finite(cls, v: Vec3 | None, info: ValidationInfo) -> Vec3 | None:
        if v is None and info.data.get("path") is None and info.data.get("orbit") is None:
            raise PydanticCustomError("missing", "Field required")  # a fixed camera needs both
        if v is not None and not all(abs(c) < float("inf") for c in v):
            raise ValueError("coordinates must be finite numbers")
        return v

    @model_validator(mode="after")
    def _frame(self) -> CameraSpec:
        if self.near >= self.far:
            raise ValueError(f"near ({self.near}) must be less than far ({self.far})")
        moving = [k for k in ("path", "orbit") if getattr(self, k) is not None]
        fixed = [k for k in ("eye", "target") if getattr(self, k) is not None]
        if len(moving) > 1 or (moving and fixed):
            raise ValueError(f"give eye and target, or path, or orbit; got {', '.join(fixed + moving)}")
        if moving:
            return self  # each frame's eye, target and up are checked by the loader (aobench/scene/path.py)
        eye, target = self.eye, self.target
        assert eye is not None and target is not None  # _finite refuses a fixed camera without both
        if tuple(eye) == tuple(target):
            raise ValueError(f"eye and target are the same point {list(eye)}")
        forward = [t - e for t, e in zip(target, eye, strict=True)]
        f_len = sum(c * c for c in forward) ** 0.5
        u_len = sum(c * c for c in self.up) ** 0.5
        cross = (
            forward[1] * self.up[2] - forward[2] * self.up[1],
            forward[2] * self.up[0] - forward[0] * self.up[2],
            forward[0] * self.up[1] - forward[1] * self.up[0],
        )
        if u_len == 0 or sum(c * c for c in cross) ** 0.5 < 1e-12 * f_len * u_len:
            raise ValueError(f"up {list(self.up)} must not be zero or parallel to the view direction (target - eye)")
        return self


class SceneFile(_Strict):
    name: Annotated[str, _name("scene name")] | None = None  # default: the file name, checked too
    description: str = ""
    tags: list[Annotated[str, Field(pattern=r"^[a-z0-9-]+$")]] = []  # what the scene stresses (aobench list)
    objects: Annotated[list[SceneObject], Field(min_length=1)]
    cameras: Annotated[list[CameraSpec], Field(min_length=1)]

    @model_validator(mode="after")
    def _unique_cameras(self) -> SceneFile:
        names = [c.name for c in self.cameras]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"camera names must be unique, repeated: {dup}")
        return self
