"""The search space of a study: which declared parameters are searched, and over what.

By default every numeric and choice parameter of the method is searched over its declared range,
except (docs/tuning.md, "Tuning"): the AO definition's own fields (a parameter whose default is the
definition's radius, falloff or weighting: changing it changes the quantity estimated, not how well
it is estimated), seeds (a seed that scores best on the training views fits their noise, which is
the overfitting a held-out split exists to expose), parameters with an infinite range bound (no
uniform or log-uniform distribution exists there; give a range), and the parameters the
experiment's entry of the method fixes. A numeric range spanning two decades or more is searched
on a log scale, as Bergstra and Bengio (JMLR 2012) advise for scale parameters.
"""

from __future__ import annotations

import math
from typing import Any

from aobench.errors import ConfigError, ParamError
from aobench.experiment.plan import SearchRange
from aobench.methods.api import Method
from aobench.methods.params import Param
from aobench.suggest import did_you_mean

LOG_RATIO = 100.0  # a range whose high / low reaches two decades is searched on a log scale


def default_excluded(p: Param) -> str | None:
    """Why ``p`` is not searched unless asked for, or None."""
    if p.from_definition is not None and p.definition_factor is None:
        return f"the AO definition's {p.from_definition}"
    if p.name == "seed":
        return "a seed"
    if p.kind in (int, float) and (p.range is None or any(math.isinf(b) for b in p.range)):
        return "no finite range"
    return None


def search_space(
    cls: type[Method], asked: list[str] | dict[str, Any] | None, fixed: dict[str, Any], where: str
) -> dict:
    """Optuna distributions by parameter name; ``where`` (file: tune.params) leads every error."""
    declared = {p.name: p for p in cls.params}
    if asked is None:
        wanted: dict[str, Any] = {n: None for n, p in declared.items() if n not in fixed and not default_excluded(p)}
    else:
        wanted = dict.fromkeys(asked) if isinstance(asked, list) else dict(asked)
    space = {}
    for name, spec in wanted.items():
        key = f"{where}.{name}"
        if name not in declared:
            raise ConfigError(
                f"{key}: method {cls.name!r} has no parameter {name!r}{did_you_mean(name, declared, what='its parameters')}"
            )
        if name in fixed:
            raise ConfigError(f"{key}: the experiment's methods entry fixes {name!r}; search it or fix it, not both")
        space[name] = _distribution(cls.name, declared[name], spec, key)
    if not space:
        raise ConfigError(f"{where}: nothing to search (method {cls.name!r}; name parameters under tune.params)")
    return space


def _distribution(owner: str, p: Param, spec: Any, key: str):
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    if isinstance(spec, list):
        try:
            values = list(dict.fromkeys(p.coerce(v, owner) for v in spec))
        except ParamError as exc:
            raise ConfigError(f"{key}: {exc}") from None
        return CategoricalDistribution(values)
    if p.kind is bool or p.choices:
        if spec is not None and spec != SearchRange():
            raise ConfigError(f"{key}: {p.name!r} is a choice; give a list of its values, not a range")
        return CategoricalDistribution([False, True] if p.kind is bool else list(p.choices or ()))
    if p.kind is str:
        raise ConfigError(f"{key}: {p.name!r} is free text; give a list of values to choose from")
    spec = SearchRange.model_validate(spec or {}) if not isinstance(spec, SearchRange) else spec
    declared = p.range or (-math.inf, math.inf)
    low = declared[0] if spec.low is None else spec.low
    high = declared[1] if spec.high is None else spec.high
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ConfigError(f"{key}: {p.name!r} has no finite range ({p.describe_range()}); give low and high")
    for bound in (low, high):
        try:
            p.coerce(p.kind(bound) if p.kind is int and float(bound).is_integer() else bound, owner)
        except ParamError as exc:
            raise ConfigError(f"{key}: {exc}") from None
    if low > high:
        raise ConfigError(f"{key}: low {low:g} is above high {high:g}")
    if p.exclusive_min and low == declared[0]:
        low = math.nextafter(low, math.inf)  # the declared bound itself is refused
    log = spec.log if spec.log is not None else (low > 0 and high / low >= LOG_RATIO)
    if log and low <= 0:
        raise ConfigError(f"{key}: a log scale needs low > 0, got {low:g}")
    if p.kind is int:
        if not (float(low).is_integer() and float(high).is_integer()):
            raise ConfigError(f"{key}: {p.name!r} is an integer; give integer low and high")
        return IntDistribution(int(low), int(high), log=bool(log))
    return FloatDistribution(float(low), float(high), log=bool(log))


def contains(distribution, value: Any) -> bool:
    """Whether ``value`` is one the distribution can give (a setting to seed the study with)."""
    from optuna.distributions import CategoricalDistribution

    if isinstance(distribution, CategoricalDistribution):
        return value in distribution.choices
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and distribution.low <= value <= distribution.high
    )


def describe(distribution) -> str:
    """One line of a distribution, for tune.json and the report."""
    from optuna.distributions import CategoricalDistribution

    if isinstance(distribution, CategoricalDistribution):
        return "one of " + ", ".join(map(str, distribution.choices))
    kind = "integer" if type(distribution).__name__ == "IntDistribution" else "real"
    scale = "log" if distribution.log else "linear"
    return f"{kind} in [{distribution.low:g}, {distribution.high:g}], {scale} scale"
