"""The closest known names to an unknown one, for "did you mean ...?" (docs/cli.md, "Errors in input").

As git, pytest and Python's own NameError do: a misspelt name gets the few known names that look like
it, by difflib's ratio (Ratcliff-Obershelp matching; a ratio of at least 0.6 is difflib's own default
for "close"), never the whole list; the whole list is said plainly only when no name is close and it
is short, else where to see it. Light: a cached rerun's replay imports it.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

CUTOFF = 0.6  # difflib.get_close_matches' default
MOST = 3  # suggestions at most
LISTED = 20  # known names said in full, when none is close, at most


def close_names(name: object, known: Iterable[object], most: int = MOST) -> list[str]:
    """The known names nearest ``name``, closest first: a name that differs in case alone, else
    difflib's close matches, then names that start with ``name``."""
    text = str(name)
    names = list(dict.fromkeys(str(k) for k in known))
    same_case = [k for k in names if k.lower() == text.lower() and k != text]
    if same_case:
        return same_case[:most]  # only the case differs: that is the name meant
    by_lower = {k.lower(): k for k in names}
    close = difflib.get_close_matches(text.lower(), list(by_lower), n=most, cutoff=CUTOFF)
    # a name cut short ('depth' for depth_storage) is close though difflib's ratio is low
    started = [k for k in names if len(text) >= 3 and k.lower().startswith(text.lower()) and k != text]
    return list(dict.fromkeys([by_lower[c] for c in close] + started))[:most]


def quoted(names: Iterable[object], joiner: str = "or") -> str:
    """'a', 'a' or 'b', 'a', 'b' or 'c' (the names as written in a file: quoted)."""
    parts = [f"'{n}'" for n in names]
    if len(parts) <= 1:
        return "".join(parts)
    return ", ".join(parts[:-1]) + f" {joiner} " + parts[-1]


def did_you_mean(name: object, known: Iterable[object], listing: str | None = None, what: str = "known") -> str:
    """What follows "unknown X 'name'": "; did you mean 'a' or 'b'?" when some known names are close;
    else the known names plainly ("; known: a, b, c"), or, when there are many or ``listing`` says
    where to see them, that ("; `aobench list` lists them"). Empty when nothing is known."""
    names = list(dict.fromkeys(str(k) for k in known))
    close = close_names(name, names)
    if close:
        return f"; did you mean {quoted(close)}?"
    if not names:
        return ""
    if listing is not None and len(names) > LISTED:
        return f"; {listing}"
    shown = ", ".join(names[:LISTED]) + (f" and {len(names) - LISTED} more" if len(names) > LISTED else "")
    return f"; {what}: {shown}"
