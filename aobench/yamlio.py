"""aobench's YAML reader, shared by scene and experiment files (and light enough for a cached rerun's
replay, which reads an experiment's output folder before anything else is imported).

YAML is read strictly (docs/scenes.md, "How files are read"): UTF-8 only, each key once per mapping,
lists and mappings nested at most :data:`MAX_DEPTH` deep, and aliases bounded in how much they expand
(:data:`ALIAS_FACTOR`, :data:`ALIAS_ALLOWANCE`). Every refusal is a :class:`yaml.MarkedYAMLError` with
the line and column of the offending text, and :func:`describe_error` words any YAML error as one line
``file:line:column: ...``, its syntax errors in words about indentation, colons, quotes and brackets.
The checks live in the loaders themselves, so ``yaml.load`` and
``yaml.compose`` with :class:`YamlLoader` are as strict as :func:`load_yaml`.

PyYAML is kept rather than ruamel.yaml 0.19 (YAML 1.2, duplicate keys refused by itself). Importing
either costs about the same (13 to 35 ms by ``python -X importtime``, December 2026, a shared 2-core
machine), and a replayed rerun reads YAML only for an experiment's ``output:`` key; but the 23 shipped
files parse in 20 to 47 ms here against 258 to 645 ms in ruamel's pure-Python parser (68 to 89 ms
with its C extension), ruamel's YAML 1.2 core schema would turn ``on``/``off``/``yes``/``no`` from booleans into text (aobench
writes a boolean parameter's range as ``on | off``), and the messages find a key's line in PyYAML's
node tree (aobench/scene/messages.py).
"""

from __future__ import annotations

import re
from typing import Any

import yaml

MAX_DEPTH = 100
"""Lists and mappings nested deeper than this are refused (no aobench file needs more than a few
levels; libyaml stops at 1000 and PyYAML's Python composer recurses once per level)."""

ALIAS_FACTOR = 10
ALIAS_ALLOWANCE = 100_000
"""Aliases may expand a file to at most ``ALIAS_FACTOR`` x its written values + ``ALIAS_ALLOWANCE``
(each value written, or each alias, counts one): reusing a camera or a sweep is far below it, and a
"billion laughs" file (nested aliases that multiply) is refused before anything walks its values, so
no consumer of the values spends more than a small multiple of the file's size."""


class YamlRefused(yaml.MarkedYAMLError):
    """Text that is valid YAML (or not decodable at all) but that aobench refuses: a key given twice,
    nesting beyond :data:`MAX_DEPTH`, an alias bomb, a byte that is not UTF-8, a value its tag cannot
    hold. ``problem_mark`` is where; ``context_mark`` the first of a duplicated key."""


def _mark(text: str, index: int) -> yaml.Mark:
    """The Mark of character ``index`` of ``text`` (0-based line and column, as PyYAML's)."""
    line = text.count("\n", 0, index)
    column = index - (text.rfind("\n", 0, index) + 1)
    return yaml.Mark("<unicode string>", index, line, column, None, None)


def decode(raw: bytes) -> str:
    """``raw`` as UTF-8 text, or YamlRefused at the first byte that is not UTF-8 (its offset, line and
    column). A file read with errors="replace" would run with U+FFFD where the byte was."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        offset = exc.start
        head = raw[:offset].decode("utf-8")  # valid up to the bad byte
        mark = _mark(head, len(head))
        raise YamlRefused(
            problem=f"not UTF-8: byte 0x{raw[offset]:02x} at byte offset {offset} (YAML files are read as UTF-8)",
            problem_mark=mark,
        ) from None


def _key_text(key: Any) -> str:
    text = repr(key)
    return text if len(text) <= 60 else text[:57] + "..."


class _Strict:
    """What both loaders add to PyYAML's safe loader: the checks of the module docstring."""

    # ------------------------------------------------ composing (PyYAML's Python composer)

    _depth = 0

    def compose_sequence_node(self, anchor):  # type: ignore[no-untyped-def]
        return self._nested(super().compose_sequence_node, anchor)  # type: ignore[misc]

    def compose_mapping_node(self, anchor):  # type: ignore[no-untyped-def]
        return self._nested(super().compose_mapping_node, anchor)  # type: ignore[misc]

    def _nested(self, compose, anchor):  # type: ignore[no-untyped-def]
        # the Python composer recurses once per level: refuse before Python's recursion limit would
        if self._depth >= MAX_DEPTH:
            raise _too_deep(self.peek_event().start_mark)  # type: ignore[attr-defined]
        self._depth += 1
        try:
            return compose(anchor)
        finally:
            self._depth -= 1

    def get_single_node(self):  # type: ignore[no-untyped-def]
        node = super().get_single_node()  # type: ignore[misc]
        if node is not None:
            check_tree(node)
        return node

    # ------------------------------------------------ constructing

    def construct_mapping(self, node, deep=False):  # type: ignore[no-untyped-def]
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, yaml.Node] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # ``<<: *base``: a key written here overrides the merged one, as YAML's merge says
                key = self.construct_object(key_node, deep=True)  # type: ignore[attr-defined]
                try:
                    first = seen.get(key)
                except TypeError:
                    continue  # unhashable: PyYAML's own message follows
                if first is not None:
                    raise YamlRefused(
                        context=f"key {_key_text(key)} first given",
                        context_mark=first.start_mark,
                        problem=f"key {_key_text(key)} is given twice in one mapping",
                        problem_mark=key_node.start_mark,
                    )
                seen[key] = key_node
        return super().construct_mapping(node, deep)  # type: ignore[misc]

    def construct_object(self, node, deep=False):  # type: ignore[no-untyped-def]
        # a tag's constructor raises ValueError on a value it cannot hold (``!!int x``, 2001-02-30)
        try:
            return super().construct_object(node, deep)  # type: ignore[misc]
        except (ValueError, TypeError, OverflowError) as exc:
            if isinstance(exc, yaml.YAMLError):
                raise
            tag = node.tag.rsplit(":", 1)[-1]
            raise YamlRefused(
                problem=f"{_key_text(node.value)} cannot be read as {tag} ({exc})", problem_mark=node.start_mark
            ) from None


def _too_deep(mark: yaml.Mark | None) -> YamlRefused:
    return YamlRefused(
        problem=f"lists and mappings nested more than {MAX_DEPTH} levels deep (the most aobench reads)",
        problem_mark=mark,
    )


def check_tree(root: yaml.Node) -> None:
    """YamlRefused when the composed document nests beyond MAX_DEPTH, holds itself through an alias, or
    expands through aliases beyond the bound of ALIAS_FACTOR; iterative, in time linear in the nodes
    written (an alias is the node it names: the tree shares it)."""
    written = 1
    height: dict[int, int] = {}
    size: dict[int, int] = {}
    cap = 1 << 62  # sizes saturate here: a bomb's expansion is astronomical, not worth exact big integers
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        children = _children(node)
        if done:
            on_path.discard(key)
            height[key] = 1 + max((height[id(c)] for c in children), default=0)
            size[key] = min(cap, 1 + sum(size[id(c)] for c in children))
            continue
        if key in height:
            continue
        if not children:  # a scalar is no level; an empty list or mapping is one
            height[key], size[key] = int(not isinstance(node, yaml.ScalarNode)), 1
            continue
        on_path.add(key)
        stack.append((node, True))
        written += len(children)
        for child in children:
            if id(child) in on_path:
                raise YamlRefused(
                    problem="an alias makes this list or mapping hold itself", problem_mark=node.start_mark
                )
            if id(child) not in height:
                stack.append((child, False))
    if height[id(root)] > MAX_DEPTH:
        node, depth = root, 1
        while depth <= MAX_DEPTH:  # down the deepest path to the first level too many
            node = max(_children(node), key=lambda c: height[id(c)])
            depth += 1
        raise _too_deep(node.start_mark)
    limit = ALIAS_FACTOR * written + ALIAS_ALLOWANCE
    if size[id(root)] > limit:
        node = root
        while True:  # the smallest list or mapping that expands beyond the bound on its own
            bigger = [c for c in _children(node) if size[id(c)] > limit]
            if not bigger:
                break
            node = bigger[0]
        raise YamlRefused(
            problem=(
                f"aliases expand the file beyond {limit} values ({ALIAS_FACTOR} x the {written} written "
                f"+ {ALIAS_ALLOWANCE}); write the values out or alias less"
            ),
            problem_mark=node.start_mark,
        )


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    return []


class YamlLoader(_Strict, yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's floats: ``1e-3`` and ``2E5`` are numbers, and the strict
    checks of the module docstring.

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
# libyaml composes the tree itself (to 1000 levels at most); check_tree bounds it as the Python one.
_CYamlLoader = None
if getattr(yaml, "CSafeLoader", None) is not None:

    class _CYamlLoader(_Strict, yaml.CSafeLoader):  # type: ignore[no-redef]
        yaml_implicit_resolvers = YamlLoader.yaml_implicit_resolvers


def load_yaml(source: str | bytes) -> Any:
    """``source`` (text, or a file's bytes: UTF-8 only, see :func:`decode`) as Python values through
    :class:`YamlLoader` (raises yaml.YAMLError). Parsed by libyaml where it is built; text that libyaml
    refuses is parsed again in Python, so an error's message and line are PyYAML's own
    (tests/test_scene.py checks that both parsers read every shipped file alike)."""
    text = decode(source) if isinstance(source, bytes) else source
    if _CYamlLoader is not None:
        try:
            return yaml.load(text, Loader=_CYamlLoader)  # a SafeLoader: plain data only
        except YamlRefused:
            raise  # the same in either parser
        except yaml.YAMLError:
            pass
    return yaml.load(text, Loader=YamlLoader)


def _at(mark: yaml.Mark | None) -> str:
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark else "above"


def syntax_words(exc: yaml.MarkedYAMLError) -> tuple[str, yaml.Mark | None]:
    """A PyYAML syntax error in words about indentation, colons, quotes and brackets (PyYAML says
    ``expected <block end>, but found '?'``), with the place to name: where the problem is, or for a
    key without its colon, the key. A problem not known here keeps PyYAML's own words."""
    problem, context = str(exc.problem or exc), str(exc.context or "")
    mark, start = exc.problem_mark or exc.context_mark, exc.context_mark
    if problem.startswith("expected <block end>"):
        if "block collection" in context:  # a list's items, then a line that is none of them
            return (
                f"this line is indented like the items of the list at {_at(start)} but is no item "
                "(each item starts with '- '; a key of the mapping around the list goes less indented)",
                mark,
            )
        return (
            f"this line is indented differently from the keys of the mapping at {_at(start)}: "
            "indent each key of a mapping by exactly as many spaces as the others, and what belongs to "
            "a key by more",
            mark,
        )
    if problem == "mapping values are not allowed here":
        return (
            "a colon here starts a mapping where none can start: text holding ': ' must be quoted "
            "(description: 'a: b'), and a key goes on its own line, indented like its neighbours",
            mark,
        )
    if problem == "could not find expected ':'":
        return "a key without its colon (write 'key: value'), or a line of text that should be quoted", start or mark
    if "that cannot start any token" in problem:
        if "'\\t'" in problem:
            return "a tab: YAML indents with spaces only", mark
        char = problem.removeprefix("found character").split("that cannot")[0].strip()
        return f"a value cannot start with {char} (a character YAML reserves): quote the text", mark
    if problem == "found unexpected end of stream" and "quoted scalar" in context:
        return f"the quote opened at {_at(start)} is never closed", start or mark
    for close, what in (("]", "list"), ("}", "mapping")):
        if problem.startswith(f"expected ',' or '{close}'"):
            return (
                f"the {what} opened at {_at(start)} with '{'[' if close == ']' else '{'}' is not closed with "
                f"'{close}' on its line, or two of its items lack the comma between them",
                mark,
            )
    if problem.startswith("found undefined alias"):
        name = problem.removeprefix("found undefined alias").strip()
        return f"the alias *{name.strip(chr(39))} names no anchor (&{name.strip(chr(39))}) written before it", mark
    if problem.startswith("did not find expected key"):
        return f"this line is indented differently from the keys of the mapping at {_at(start)}", mark
    if problem.startswith("did not find expected '-' indicator"):
        return f"this line is indented differently from the items ('- ') of the list at {_at(start)}", mark
    return problem, mark


def describe_error(path: object, exc: yaml.YAMLError, text: str | None = None) -> str:
    """``exc`` as one line ``path:line:column: ...`` (1-based): a syntax error in plain words
    (:func:`syntax_words`), a refusal (YamlRefused) in its own words, a duplicated key with the place of each. ``text``, the
    decoded file, places an error PyYAML gives by character position only (an unprintable character)."""
    if isinstance(exc, YamlRefused):
        mark = exc.problem_mark
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else str(path)
        first = exc.context_mark
        if first is not None:  # a duplicated key: where it is given again, and where first
            return f"{where}: {exc.problem} (first at {path}:{first.line + 1}:{first.column + 1})"
        return f"{where}: {exc.problem}"
    if isinstance(exc, yaml.MarkedYAMLError):
        words, mark = syntax_words(exc)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else str(path)
        return f"{where}: YAML syntax error: {words}"
    if isinstance(exc, yaml.reader.ReaderError):
        where = str(path)
        if text is not None and 0 <= exc.position <= len(text):
            mark = _mark(text, exc.position)
            where = f"{path}:{mark.line + 1}:{mark.column + 1}"
        code = ord(exc.character) if isinstance(exc.character, str) else exc.character
        return f"{where}: YAML syntax error: unacceptable character #x{code:04x}: {exc.reason}"
    return f"{path}: YAML error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
