"""Validation errors of scene and experiment files as plain messages naming file, line and key.

pydantic's own texts speak of its internals ("Input should be a valid dictionary or instance of
MethodSpec", "constrained-float", "Field required"); a user wrote YAML, so every message here says
what the file should hold in YAML's terms (a mapping, a list, a number, text) and what it holds.
docs/cli.md, "Errors in input", promises one message per problem with file, line and key.
"""

from __future__ import annotations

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


def _line_of(root: yaml.Node | None, loc: tuple) -> int | None:
    """1-based line of the YAML node at ``loc`` (the deepest one that exists)."""
    node, line = root, None
    for part in loc:
        if node is None:
            break
        line = node.start_mark.line + 1
        if isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            node = node.value[part] if part < len(node.value) else None
        elif isinstance(node, yaml.MappingNode):
            node = next((v for k, v in node.value if k.value == part), None)
        else:
            node = None
    if node is not None:
        line = node.start_mark.line + 1
    return line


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


def _problem(err: ErrorDetails) -> str:
    """One plain sentence on one pydantic error (the location is said apart)."""
    kind, ctx, value = err["type"], err.get("ctx") or {}, err.get("input")
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "missing (required)"
    if kind == "union_tag_invalid":
        tags = str(ctx.get("expected_tags", "")).replace("'", "")
        return f"unknown {str(ctx.get('discriminator', '')).strip(chr(39))} {ctx.get('tag')!r} (expected one of {tags})"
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


def validation_message(path: str, exc: ValidationError, data: Any, root: yaml.Node | None) -> str:
    """Every error of ``exc`` as ``file:line: key: problem``, one line each.

    Errors at one key are merged into one line ('expected a number or a list of 3 values'): a union
    (``scale: 2`` or ``scale: [1, 2, 3]``) fails once per branch. A list that is too short for a
    fixed-length value fails once per missing item; that is said once, as the length expected.
    """
    problems: dict[tuple, list[str]] = {}
    mismatches: dict[tuple, list[str]] = {}  # a union's branch of another kind of value (a list for a mapping)
    lists: dict[tuple, int] = {}  # a fixed-length list's key -> the number of values it needs
    for err in exc.errors():
        loc = _clean_loc(tuple(err["loc"]), data, missing=err["type"] == "missing")
        if err["type"] == "missing" and loc and isinstance(loc[-1], int):
            lists[loc[:-1]] = max(lists.get(loc[:-1], 0), loc[-1] + 1)
            problems.setdefault(loc[:-1], [])
            continue
        problems.setdefault(loc, []).append(_problem(err))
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
        line = _line_of(root, loc)
        where = f"{path}:{line}" if line else path
        lines += [f"{where}: {_dotted(loc)}: {p}" for p in found]
    return "\n".join(lines)
