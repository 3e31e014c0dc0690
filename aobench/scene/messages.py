"""Validation errors of scene and experiment files as plain messages naming file, line and key.

pydantic's own texts speak of its internals ("Input should be a valid dictionary or instance of
MethodSpec", "constrained-float", "Field required"); a user wrote YAML, so every message here says
what the file should hold in YAML's terms (a mapping, a list, a number, text) and what it holds.
docs/cli.md, "Errors in input", promises one message per problem with file, line, column and key.
"""

from __future__ import annotations

import typing
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails


def _clean_loc(loc: tuple, data: Any, missing: bool = False) -> tuple:
    """pydantic's error location with only the keys and indices of the file.

    A discriminated union adds its tag (the object's ``shape``) right after the list index, and a
    plain union adds the name of the branch that failed (``constrained-float``, ``tuple[...]``);
    neither names a key of the file, so both are dropped (a tag even when a key has the same name).
    A branch's name is a part that is no key of the value there (a key that is not there is one only
    for a ``missing`` error).
    """
    out: list = []
    node = data
    after_index = False
    for part in loc:
        if isinstance(part, int):
            out.append(part)
            node = node[part] if isinstance(node, list) and part < len(node) else None
            after_index = True
            continue
        if after_index and isinstance(node, dict) and node.get("shape") == part:
            after_index = False
            continue  # the union's tag
        after_index = False
        if node is not None and (not isinstance(node, dict) or (part not in node and not missing)):
            continue  # a union's branch
        out.append(part)
        node = node.get(part) if isinstance(node, dict) else None
    return tuple(out)


def _dotted(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out or "(top level)"


def _node_at(data: Any, loc: tuple) -> Any:
    node = data
    for part in loc:
        if isinstance(part, int) and isinstance(node, list) and part < len(node):
            node = node[part]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return None
    return node


def _mark_of(root: yaml.Node | None, loc: tuple, key: bool = False) -> yaml.Mark | None:
    """The start of the YAML node at ``loc`` (the deepest one that exists); with ``key``, of the key
    that names it in its mapping (where an unknown key is written)."""
    node: yaml.Node | None = root
    mark = None
    for part in loc:
        if node is None:
            break
        mark = node.start_mark
        key_node = None
        if isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            node = node.value[part] if part < len(node.value) else None
        elif isinstance(node, yaml.MappingNode):
            key_node, node = next(((k, v) for k, v in node.value if k.value == part), (None, None))
        else:
            node = None
        if key and key_node is not None and part is loc[-1]:
            return key_node.start_mark
    if node is not None:
        mark = node.start_mark
    return mark


def _line_of(root: yaml.Node | None, loc: tuple) -> int | None:
    """1-based line of the YAML node at ``loc`` (the deepest one that exists)."""
    mark = _mark_of(root, loc)
    return None if mark is None else mark.line + 1


def position(path: str, root: yaml.Node | None, loc: tuple, key: bool = False, value: Any = None) -> str:
    """``path:line:column`` (1-based, as every YAML error of aobench) of the node at ``loc``: with
    ``key``, of the key that names it; with ``value``, of that item of a list there (one value of a
    sweep). Just ``path`` when the file holds no such node, or when the node found is not what
    ``loc`` names (a key or a name other than the last part or ``value``: a study's trial settings,
    which replace the file's methods)."""
    node = _node_at_tree(root, loc)
    if node is None:
        return path
    mark = _mark_of(root, loc, key)
    if isinstance(node, yaml.SequenceNode) and value is not None and not isinstance(value, list | dict):
        item = next((n for n in node.value if isinstance(n, yaml.ScalarNode) and n.value == str(value)), None)
        mark = item.start_mark if item is not None else mark
    elif isinstance(node, yaml.ScalarNode) and isinstance(value, str) and node.value != value:
        return path
    return path if mark is None else f"{path}:{mark.line + 1}:{mark.column + 1}"


def _node_at_tree(root: yaml.Node | None, loc: tuple) -> yaml.Node | None:
    """The YAML node at exactly ``loc``, else None."""
    node = root
    for part in loc:
        if isinstance(node, yaml.SequenceNode) and isinstance(part, int) and part < len(node.value):
            node = node.value[part]
        elif isinstance(node, yaml.MappingNode):
            node = next((v for k, v in node.value if k.value == part), None)
        else:
            return None
    return node


def compose_file(path: Any) -> yaml.Node | None:
    """The node tree of the YAML file ``path`` (for a message's line and column), None when it cannot
    be read or parsed: a message must not fail for want of a position."""
    from pathlib import Path

    from aobench.yamlio import YamlLoader, decode

    try:
        return yaml.compose(decode(Path(path).read_bytes()), Loader=YamlLoader)
    except (OSError, yaml.YAMLError, ValueError):
        return None


def _annotation_models(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models an annotation holds: itself, a union's branches, a list's or a mapping's items."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        out += _annotation_models(arg)
    return out


def known_keys(model: type[BaseModel] | None, data: Any, loc: tuple) -> list[str]:
    """The keys a mapping at ``loc`` may hold, by the model's fields; of a union's branches, those of
    the branch that shares most keys with what the file holds there. Empty when unknown."""
    if model is None:
        return []
    candidates: list[type[BaseModel]] = [model]
    for part in loc:
        if isinstance(part, int):
            continue  # a list's items: _annotation_models took the item type already
        found: list[type[BaseModel]] = []
        for cls in candidates:
            field = cls.model_fields.get(part)
            if field is not None:
                found += _annotation_models(field.annotation)
        candidates = list(dict.fromkeys(found))
        if not candidates:
            return []
    given = _node_at(data, loc)
    given_keys = set(given) if isinstance(given, dict) else set()

    def keys(cls: type[BaseModel]) -> list[str]:
        return [f.alias or name for name, f in cls.model_fields.items()]

    def fits(cls: type[BaseModel]) -> bool:
        # a discriminated union's branch names its tag as a Literal (shape: sphere): the file's value picks it
        for name, f in cls.model_fields.items():
            if typing.get_origin(f.annotation) is typing.Literal and name in given_keys:
                if given[name] not in typing.get_args(f.annotation):
                    return False
        return True

    fitting = [cls for cls in candidates if fits(cls)] or candidates
    best = max(fitting, key=lambda cls: len(given_keys & set(keys(cls))))
    return keys(best)


def _model_named(name: str) -> type[BaseModel] | None:
    """aobench's pydantic model called ``name`` (the class a ``model_type`` error names)."""
    todo = list(BaseModel.__subclasses__())
    while todo:
        cls = todo.pop()
        if cls.__name__ == name and cls.__module__.startswith("aobench"):
            return cls
        todo += cls.__subclasses__()
    return None


def _mapping(class_name: str | None) -> str:
    """'a mapping with keys name, params, zip', preceded by the model's shorthand when it has one."""
    model = _model_named(class_name) if class_name else None
    if model is None:
        return "a mapping"
    text = f"a mapping with keys {', '.join(model.model_fields)}"
    shorthand = getattr(model, "shorthand", None)
    return f"{shorthand}, or {text}" if shorthand else text


def _shown(value: Any) -> str:
    """A value as YAML would show it: 'big', 2.5, true, null, a mapping, a list of 2."""
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    if isinstance(value, bool) or value is None:
        return {True: "true", False: "false", None: "null"}[value]
    return f"{value:g}" if isinstance(value, float) else str(value)


def _bound(ctx: dict, key: str) -> str:
    value = ctx.get(key)
    return f"{value:g}" if isinstance(value, float) else str(value)


def _expected(err: ErrorDetails) -> str | None:
    """What the value should be, in plain words ('a number > 0'), or None when pydantic's text is already
    the problem itself (a validator's own message, a missing or unknown key)."""
    kind, ctx = err["type"], err.get("ctx") or {}
    plain = {
        "dict_type": "a mapping",
        "model_attributes_type": "a mapping",
        "list_type": "a list",
        "tuple_type": "a list",
        "set_type": "a list",
        "float_parsing": "a number",
        "float_type": "a number",
        "finite_number": "a finite number",
        "int_parsing": "a whole number",
        "int_type": "a whole number",
        "int_from_float": "a whole number",
        "bool_parsing": "true or false",
        "bool_type": "true or false",
        "string_type": "text",
        "string_too_short": "non-empty text",
        "none_required": "nothing (null)",
    }
    if kind in plain:
        return plain[kind]
    if kind == "model_type":
        return _mapping(ctx.get("class_name"))
    if kind == "literal_error":
        return str(ctx.get("expected", "")).replace("'", "")  # 'none, linear or quadratic'
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op, key = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"), "less_than": ("<", "lt")}.get(
            kind, ("<=", "le")
        )
        return f"a number {op} {_bound(ctx, key)}"
    if kind == "string_pattern_mismatch":
        return f"text matching the pattern {ctx.get('pattern')}"
    if kind in ("too_short", "too_long"):
        most = kind == "too_long"
        n = ctx.get("max_length" if most else "min_length")
        return f"at {'most' if most else 'least'} {n} item{'s' if n != 1 else ''}"
    return None


def _problem(err: ErrorDetails, known: list[str] | None = None) -> str:
    """One plain sentence on one pydantic error (the location is said apart); ``known``: the keys
    an unknown key could have meant."""
    kind, ctx, value = err["type"], err.get("ctx") or {}, err.get("input")
    if kind == "extra_forbidden":
        from aobench.suggest import did_you_mean

        return "unknown key" + did_you_mean(err["loc"][-1], known or [], what="the keys here are")
    if kind == "missing":
        return "missing (required)"
    if kind == "union_tag_invalid":
        from aobench.suggest import did_you_mean

        tags = [t.strip().strip("'") for t in str(ctx.get("expected_tags", "")).split(",")]
        what = str(ctx.get("discriminator", "")).strip(chr(39))
        return f"unknown {what} {ctx.get('tag')!r}" + did_you_mean(ctx.get("tag"), tags, what=f"the {what}s are")
    if kind == "union_tag_not_found":
        return f"missing key {str(ctx.get('discriminator', '')).strip(chr(39))}"
    expected = _expected(err)
    if expected is None:  # a validator's own message (already plain), or a type this module does not know
        msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
        return msg.replace("Input should be a valid ", "expected a ").replace("Input should be ", "expected ")
    if kind in ("too_short", "too_long"):
        return f"expected {expected}, got {ctx.get('actual_length')}"
    return f"expected {expected}, got {_shown(value)}"


_CONTAINER_TYPES = ("list_type", "tuple_type", "dict_type", "model_type", "model_attributes_type")


def validation_message(
    path: str, exc: ValidationError, data: Any, root: yaml.Node | None, model: type[BaseModel] | None = None
) -> str:
    """Every error of ``exc`` as ``file:line:column: key: problem``, one line each; an unknown key
    with the closest keys ``model`` allows there ("did you mean ...", aobench/suggest.py).

    Errors at one key are merged into one line ('expected a number or a list of 3 values'): a union
    (``scale: 2`` or ``scale: [1, 2, 3]``) fails once per branch. A list that is too short for a
    fixed-length value fails once per missing item; that is said once, as the length expected.
    """
    problems: dict[tuple, list[str]] = {}
    mismatches: dict[tuple, list[str]] = {}  # a union's branch of another kind of value (a list for a mapping)
    lists: dict[tuple, int] = {}  # a fixed-length list's key -> the number of values it needs
    unknown_keys: set[tuple] = set()  # placed at the key, not its value
    for err in exc.errors():
        loc = _clean_loc(tuple(err["loc"]), data, missing=err["type"] == "missing")
        if err["type"] == "missing" and loc and isinstance(loc[-1], int):
            lists[loc[:-1]] = max(lists.get(loc[:-1], 0), loc[-1] + 1)
            problems.setdefault(loc[:-1], [])
            continue
        known = known_keys(model, data, loc[:-1]) if err["type"] == "extra_forbidden" and loc else None
        problems.setdefault(loc, []).append(_problem(err, known))
        if err["type"] == "extra_forbidden":
            unknown_keys.add(loc)
        if err["type"] in _CONTAINER_TYPES:
            mismatches.setdefault(loc, []).append(problems[loc][-1])
    # a union one of whose branches got into the value (ao: {radius: wide} fails in ao.radius) is said by
    # that branch's error; "expected a list, got a mapping" from the other branch would only mislead
    for loc, texts in mismatches.items():
        if any(len(other) > len(loc) and other[: len(loc)] == loc for other in problems):
            problems[loc] = [t for t in problems[loc] if t not in texts]
            if not problems[loc] and loc not in lists:
                del problems[loc]
    lines = []
    for loc, found in problems.items():
        if loc in lists:
            given = _node_at(data, loc)
            found.append(f"expected a list of {lists[loc]} values, got {_shown(given)}")
        found = list(dict.fromkeys(found))
        if len(found) > 1 and all(p.startswith("expected ") for p in found):
            # 'expected a number, got a list of 2' + 'expected a list of 3 values, got a list of 2': one sentence
            wants = [p.removeprefix("expected ").split(", got ")[0] for p in found]
            got = found[-1].split(", got ", 1)[1] if ", got " in found[-1] else None
            found = ["expected " + " or ".join(wants) + (f", got {got}" if got else "")]
        mark = _mark_of(root, loc, key=loc in unknown_keys)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else path
        lines += [f"{where}: {_dotted(loc)}: {p}" for p in found]
    return "\n".join(lines)
