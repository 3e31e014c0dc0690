"""Method parameters, declared once: name, type, default, allowed range, one line of meaning.

Validation, the `aobench list` table, the parameter tables of docs/methods.md and the experiment
schema all read the same declaration, so they cannot disagree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from aobench.definition import AODefinition
from aobench.errors import ParamError

KINDS = (int, float, bool, str)
DEFINITION_FIELDS = ("radius", "falloff", "weighting")


class DeclarationError(ValueError):
    """A method whose declaration is malformed; raised when it registers."""


@dataclass(frozen=True)
class Param:
    """One declared parameter.

    ``range`` bounds int and float parameters (inclusive; ``exclusive_min`` makes the lower
    bound strict, as for a radius > 0); ``choices`` lists the values of a str parameter.
A float must be finite unless ``allow_inf`` admits +-inf (a range bound of inf is then
reachable); NaN is always refused. A non-finite value would otherwise reach the shader as a
``#define`` that no GLSL compiler reads as a number (docs/plugins.md, "Methods as plugins").
    ``from_definition`` names a field of the AO definition (radius, falloff, weighting) that
    supplies the default, which is then None in the declaration; with ``definition_factor`` the
    default is that factor times the definition's radius, so a scene-unit default (SSAO's depth
    bias) follows the radius and so the scene's scale (docs/plugins.md, "Methods as plugins").
    ``scales_with_scene`` marks a float in scene units other than those taken from the
    definition: the stress suite's scale invariance multiplies it by the scene's scale.
    ``unused_when`` = (other parameter, value) declares that this one has no effect when the other
    has that value (HBAO's ``seed`` with ``jitter: none``): a plan then sets it to its default, so
    settings that differ only there are rendered and timed once (docs/experiments.md, "Experiment files").
    """

    name: str
    kind: type
    default: Any
    meaning: str
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    exclusive_min: bool = False
    from_definition: str | None = None
    allow_inf: bool = False
    definition_factor: float | None = None
    scales_with_scene: bool = False
    unused_when: tuple[str, Any] | None = None

    def check_declaration(self, owner: str) -> None:
        where = f"method {owner!r}, parameter {self.name!r}"
        if not self.name.isidentifier():
            raise DeclarationError(f"{where}: the name must be an identifier")
        if self.kind not in KINDS:
            raise DeclarationError(f"{where}: kind must be one of int, float, bool, str, got {self.kind!r}")
        if not self.meaning.strip():
            raise DeclarationError(f"{where}: a one-line meaning is required")
        if self.range is not None:
            if self.kind not in (int, float):
                raise DeclarationError(f"{where}: only int and float parameters take a range")
            lo, hi = self.range
            if not lo <= hi:
                raise DeclarationError(f"{where}: range {self.range} is empty")
        if self.allow_inf and self.kind is not float:
            raise DeclarationError(f"{where}: only float parameters take allow_inf")
        if self.scales_with_scene and self.kind is not float:
            raise DeclarationError(f"{where}: only float parameters take scales_with_scene (a length in scene units)")
        if self.definition_factor is not None:
            factor = self.definition_factor
            if self.kind is not float or self.from_definition != "radius":
                raise DeclarationError(f"{where}: definition_factor needs a float parameter from_definition='radius'")
            if not (isinstance(factor, int | float) and math.isfinite(factor) and factor > 0):
                raise DeclarationError(f"{where}: definition_factor must be a finite number > 0, got {factor!r}")
        if self.choices is not None and (self.kind is not str or not self.choices):
            raise DeclarationError(f"{where}: choices must be a non-empty tuple of a str parameter")
        if self.from_definition is not None:
            if self.from_definition not in DEFINITION_FIELDS:
                raise DeclarationError(f"{where}: from_definition must be one of {DEFINITION_FIELDS}")
            if self.default is not None:
                raise DeclarationError(f"{where}: a default taken from the AO definition must be None")
            return
        try:
            self.coerce(self.default, owner)
        except ParamError as exc:
            raise DeclarationError(f"{where}: the default is invalid ({exc})") from None

    def coerce(self, value: Any, owner: str) -> Any:
        """The value as this parameter's type, or a ParamError naming method, parameter and value."""
        where = f"method {owner!r}: parameter {self.name!r}"
        kind = self.kind
        ok = (
            (kind is bool and isinstance(value, bool))
            or (kind is int and isinstance(value, int) and not isinstance(value, bool))
            or (kind is float and isinstance(value, int | float) and not isinstance(value, bool))
            or (kind is str and isinstance(value, str))
        )
        if not ok:
            raise _at(ParamError(f"{where} must be {kind.__name__}, got {value!r}"), self.name, value)
        if kind is float:
            value = float(value)
            if math.isnan(value):
                raise _at(ParamError(f"{where} must be a number, got NaN"), self.name, value)
            if math.isinf(value) and not self.allow_inf:
                raise _at(ParamError(f"{where} must be a finite number, got {value!r}"), self.name, value)
        if self.range is not None:
            lo, hi = self.range
            low_ok = value > lo if self.exclusive_min else value >= lo
            if not (low_ok and value <= hi):
                raise _at(
                    ParamError(f"{where} = {value!r} is outside its range {self.describe_range()}"), self.name, value
                )
        if self.choices is not None and value not in self.choices:
            from aobench.suggest import did_you_mean

            hint = did_you_mean(value, self.choices, what="they are")
            raise _at(ParamError(f"{where} = {value!r} is not one of its choices{hint}"), self.name, value)
        return value

    def describe_range(self) -> str:
        if self.choices:
            return " | ".join(self.choices)
        if self.range:
            lo, hi = self.range
            # an infinite bound is open unless the parameter admits inf
            left = "(" if self.exclusive_min or (math.isinf(lo) and not self.allow_inf) else "["
            right = ")" if math.isinf(hi) and not self.allow_inf else "]"
            return f"{left}{number_text(lo, self.kind)}, {number_text(hi, self.kind)}{right}"
        return "on | off" if self.kind is bool else ""

    def describe_default(self) -> str:
        if self.definition_factor is not None:
            return f"{self.definition_factor:g} x AO definition's radius"
        if self.from_definition:
            return f"AO definition's {self.from_definition}"
        if self.kind is bool:
            return "on" if self.default else "off"
        return str(self.default)


def number_text(value: float, kind: type = float) -> str:
    """A bound as people write it: 2147483647 (not 2.14748e+09), 16384, 0.5, 1e9, inf."""
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if kind is int or (float(value).is_integer() and abs(value) < 1e15 and len(str(int(value))) <= 7):
        return str(int(value))
    text = f"{value:.6g}"
    mantissa, _, exponent = text.partition("e")
    return mantissa + (f"e{int(exponent)}" if exponent else "")


def _at(error: ParamError, param: str, value: Any = None, key: bool = False) -> ParamError:
    """``error`` marked with the parameter it is about (and the value, or ``key`` for an unknown
    name), so that the experiment planner can name the file's line and column of it."""
    error.param, error.value, error.key = param, value, key  # type: ignore[attr-defined]
    return error


def resolve_params(
    owner: str, declared: tuple[Param, ...], given: Mapping[str, Any], definition: AODefinition | None = None
) -> dict[str, Any]:
    """Every declared parameter with its value: given, else the default (or the AO definition's)."""
    by_name = {p.name: p for p in declared}
    unknown = sorted(set(given) - set(by_name))
    if unknown:
        from aobench.suggest import did_you_mean

        hint = did_you_mean(unknown[0], by_name, what="its parameters")
        raise _at(ParamError(f"method {owner!r} has no parameter {unknown[0]!r}{hint}"), unknown[0], key=True)
    out: dict[str, Any] = {}
    for p in declared:
        if p.name in given:
            out[p.name] = p.coerce(given[p.name], owner)
        elif p.from_definition:
            value = getattr(definition or AODefinition(), p.from_definition)
            out[p.name] = p.coerce(value if p.definition_factor is None else p.definition_factor * value, owner)
        else:
            out[p.name] = p.default
    return out


PRESETS = ("low", "medium", "high")  # parameter sets for three time budgets (docs/methods.md, "Presets")
PRESET_KEY = "preset"


def with_preset(owner: str, presets: Mapping[str, Mapping[str, Any]], given: Mapping[str, Any]) -> dict[str, Any]:
    """``given`` with its ``preset`` replaced by that preset's values; values given explicitly win."""
    if PRESET_KEY not in given:
        return dict(given)
    name = given[PRESET_KEY]
    if not isinstance(name, str) or name not in presets:
        from aobench.suggest import did_you_mean

        hint = did_you_mean(name, presets, what="its presets") or "; it declares no presets"
        raise _at(ParamError(f"method {owner!r} has no preset {name!r}{hint}"), PRESET_KEY, name)
    return {**presets[name], **{k: v for k, v in given.items() if k != PRESET_KEY}}


def check_presets(owner: str, declared: tuple[Param, ...], presets: Any) -> None:
    """Presets are named from PRESETS and each is a valid setting of declared parameters."""
    if not isinstance(presets, Mapping):
        raise DeclarationError(f"method {owner!r}: presets must be a mapping of preset name to parameters")
    if any(p.name == PRESET_KEY for p in declared):
        raise DeclarationError(f"method {owner!r}: {PRESET_KEY!r} names a preset; no parameter may take that name")
    for name, values in presets.items():
        if name not in PRESETS:
            raise DeclarationError(f"method {owner!r}: preset {name!r} is not one of {list(PRESETS)}")
        if not isinstance(values, Mapping):
            raise DeclarationError(f"method {owner!r}: preset {name!r} must be a mapping of parameters")
        try:
            resolve_params(owner, declared, values)
        except ParamError as exc:
            raise DeclarationError(f"method {owner!r}: preset {name!r} is invalid ({exc})") from None


def canonical_params(owner: str, declared: tuple[Param, ...], params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` with every parameter that has no effect (its ``unused_when`` holds) at its default."""
    out = dict(params)
    for p in declared:
        if p.unused_when is not None and out.get(p.unused_when[0]) == p.unused_when[1]:
            out[p.name] = p.default
    return out


def check_unused_when(owner: str, declared: tuple[Param, ...]) -> None:
    """Each ``unused_when`` names another declared parameter and one of its valid values."""
    by_name = {p.name: p for p in declared}
    for p in declared:
        if p.unused_when is None:
            continue
        where = f"method {owner!r}, parameter {p.name!r}"
        if not (isinstance(p.unused_when, tuple) and len(p.unused_when) == 2):
            raise DeclarationError(f"{where}: unused_when must be (parameter, value)")
        other, value = p.unused_when
        if other not in by_name or other == p.name:
            raise DeclarationError(f"{where}: unused_when names {other!r}, not another parameter")
        if p.default is None:
            raise DeclarationError(f"{where}: a parameter with unused_when needs a declared default")
        try:
            by_name[other].coerce(value, owner)
        except ParamError as exc:
            raise DeclarationError(f"{where}: unused_when value is invalid ({exc})") from None


# The parameters that the screen-space horizon methods (hbao, hbao_plus, gtao, vbao) declare alike,
# declared here once so their ranges and wording cannot drift apart.
JITTER_CHOICES = ("none", "hash", "interleaved4x4", "spatiotemporal")  # aobench/glsl/jitter.glsl's modes


def radius_param() -> Param:
    """R, from the AO definition unless given."""
    return Param(
        "radius",
        float,
        None,
        "radius of influence R (scene units)",
        range=(0.0, 1e9),
        exclusive_min=True,
        from_definition="radius",
    )


def max_radius_px_param(default: float = 128.0) -> Param:
    """The clamp of R projected to pixels (R * focal_px / z)."""
    return Param("max_radius_px", float, default, "clamp of the radius projected to pixels", range=(1.0, 16384.0))


def jitter_params(meaning: str) -> tuple[Param, Param]:
    """``jitter`` (aobench/glsl/jitter.glsl's modes, default hash; ``meaning`` says what it moves) and
    its ``seed``, unused without a jitter."""
    return (
        Param("jitter", str, "hash", meaning, choices=JITTER_CHOICES),
        Param("seed", int, 0, "seed of the jitter pattern", range=(0, 2**31 - 1), unused_when=("jitter", "none")),
    )
