"""aobench's YAML reader, shared by scene and experiment files (and light enough for a cached rerun's
replay, which reads an experiment's output folder before anything else is imported)."""

from __future__ import annotations

import re

import yaml


class YamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's floats: ``1e-3`` and ``2E5`` are numbers.

    PyYAML resolves floats by the YAML 1.1 pattern, which needs a dot in the mantissa and a sign
    in the exponent, so ``1e-3`` would reach a parameter as the string '1e-3'. YAML 1.2 (core
    schema, section 10.3.2) reads ``[-+]?(\\.[0-9]+|[0-9]+(\\.[0-9]*)?)([eE][-+]?[0-9]+)?`` as a float;
    this pattern adds it to 1.1's (``.inf``, ``.nan``, ``1_000.5``, ``190:20:30.15``), so no
    value that was a float stops being one. Every YAML read of aobench goes through it.
    """


YamlLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:float"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.VERBOSE,
    ),
    list("-+0123456789."),
)


# The same loader on libyaml's parser (PyYAML's C extension, where it is built): the resolvers and
# constructors above are PyYAML's Python ones, so values come out the same, about 8 times faster (the
# YAML of a cached rerun's experiment and six scenes took a tenth of a second in the Python parser).
_CYamlLoader = None
if getattr(yaml, "CSafeLoader", None) is not None:

    class _CYamlLoader(yaml.CSafeLoader):  # type: ignore[no-redef]
        yaml_implicit_resolvers = YamlLoader.yaml_implicit_resolvers


def load_yaml(text: str):
    """``text`` as Python values through :class:`YamlLoader` (raises yaml.YAMLError). Parsed by libyaml
    where it is built; text that libyaml refuses is parsed again in Python, so an error's message and
    line are PyYAML's own (tests/test_scene.py checks that both parsers read every shipped file alike)."""
    if _CYamlLoader is not None:
        try:
            return yaml.load(text, Loader=_CYamlLoader)  # a SafeLoader: plain data only
        except yaml.YAMLError:
            pass
    return yaml.load(text, Loader=YamlLoader)
