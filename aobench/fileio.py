"""Writing files whole or not at all: to a temporary name beside the target, then renamed into place.

Also the check every verb makes of its output path before it does any work (docs/cli.md, "Command
line"), the one message for a write that fails for want of space or permission, and the checks of
the names that become folder names (scene, camera, experiment) and of paths built from them.
"""

from __future__ import annotations

import errno
import os
import re
import secrets
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from aobench.errors import UserError

# OS errors of a write that are the environment's, not a bug: a full disk or quota, a read-only
# file system, no permission, a file over the size limit
_ENVIRONMENT_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG}


class WriteError(UserError):
    """A file that could not be written (a full disk, a read-only folder); the message names the path."""


def write_error(exc: BaseException | None, path: str | Path | None = None) -> WriteError | None:
    """The WriteError for ``exc`` when it, or an exception it was raised from or during, is an OS error
    of the environment (a full disk, say); None when it is not. Writers such as zipfile or imageio may
    wrap the OSError, so the whole chain is searched, and a file is named wherever the chain names one:
    ``path``, a WriteError already made (a buffered file that failed to flush fails once more when it is
    closed, and that second error names no file) or the OSError's own file name."""
    seen = set()
    unnamed: OSError | None = None
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, WriteError) and path is None:
            return exc
        if isinstance(exc, OSError) and exc.errno in _ENVIRONMENT_ERRNOS:
            where = path if path is not None else exc.filename
            if where is not None:
                return WriteError(f"cannot write {where}: {exc.strerror or os.strerror(exc.errno)}")
            unnamed = unnamed or exc
        exc = exc.__cause__ or exc.__context__
    if unnamed is not None:  # a writer that named no file, and no caller that did (writing() names one)
        return WriteError(f"cannot write a file: {unnamed.strerror or os.strerror(unnamed.errno or 0)}")
    return None


@contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """An OS error of the environment inside (a full disk) becomes a WriteError naming ``path``: for
    writes that do not go through atomic_write, whose OSError names no file (a buffered file's flush)."""
    try:
        yield
    except OSError as exc:
        error = write_error(exc, path)
        if error is None:
            raise
        raise error from None


# A new file only (O_EXCL), never through a link, not inherited by child processes
_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


def _temporary(path: str) -> tuple[int, str]:
    """A new, empty file beside ``path`` (``.<name>.<random>.tmp``) and its descriptor. Created with mode
    0666, which the kernel reduces by the process's umask: the mode open() gives (mkstemp's is 0600),
    without reading the umask (os.umask can only read it by setting it, which races with threads)."""
    folder, name = os.path.split(path)
    for _ in range(100):
        tmp = os.path.join(folder, f".{name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, _CREATE, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no unused temporary name", path)


def atomic_write(path: str | Path, write: Callable[[BinaryIO], object]) -> Path:
    """Call ``write(fh)`` on a temporary file and rename it to ``path``: a reader (or a process killed
    mid-write) never sees a half-written file; a failed write leaves nothing behind. The file gets the
    mode ``open()`` would give it (0666 less the umask: 0644 under umask 022). A full disk or a folder
    that cannot be written is a WriteError naming ``path``. Paths are handled as strings: a cached
    rerun writes hundreds of files, and pathlib's objects cost a fifth of each write."""
    target = os.fspath(path)
    try:
        try:
            fd, tmp = _temporary(target)
        except FileNotFoundError:  # the folder is made only when it is missing (a run folder copies hundreds of files)
            os.makedirs(os.path.dirname(target) or ".", exist_ok=True)
            fd, tmp = _temporary(target)
    except OSError as exc:
        raise (write_error(exc, path) or exc) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, target)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        error = write_error(exc, path)
        if error is not None:
            raise error from None
        raise
    return Path(path)


STORE_FOLDER = ".store"
"""The content-addressed store's folder inside an output folder (docs/experiments.md, "Skipping what a scene does not need")."""


def check_output_path(
    value: str | os.PathLike[str], what: str, base: Path | None = None, thing: str = "folder"
) -> Path:
    """The check every verb makes of an output path it is given (an option such as ``--out``, or an
    experiment's ``output:`` key, relative to ``base``) before any work; ``what`` names the option or
    key, ``thing`` what the path must name (folder or file). Refused, with one message naming both:
    an empty or blank path (``Path("")`` is the current folder, where a run would then write without
    being asked to), a NUL byte, and a path inside a store's folder (``.store``) or the store itself:
    a run there puts a run folder and a second store inside the first, whose entries are written only
    by the store. The path, joined to ``base``; nothing is created (check_output_dir checks more)."""
    text = os.fspath(value)
    if not text.strip():
        here = " (. is the current folder)" if thing == "folder" else ""
        raise UserError(f"{what} {text!r} is an empty path: name a {thing}{here}")
    if "\0" in text:
        raise UserError(f"{what} {text!r} holds a NUL byte, which no path may hold")
    path = base / text if base is not None else Path(text)
    try:
        resolved = path.resolve()
    except (OSError, RuntimeError):  # a loop of symbolic links: the folder check names it
        resolved = path.absolute()
    for folder in (resolved, *resolved.parents):
        if folder.name == STORE_FOLDER:
            inside = "is" if folder == resolved else "lies inside"
            raise UserError(
                f"{what} {text} {inside} {folder}, an output folder's store, which holds only its entries: "
                f"give a {thing} outside it"
            )
    return path


def check_output_dir(path: str | Path, what: str) -> Path:
    """UserError unless ``path`` is a folder files can be written into, or can be made one: its nearest
    existing ancestor must be a folder this process can create files in (and check_output_path's
    checks). Nothing is created, so a verb can call this before any work and leave nothing behind
    when it refuses. Give the option's text, not a Path made of it, or an empty one goes unseen."""
    path = check_output_path(path, what)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        where = "exists and is not a folder" if existing == path else f"cannot be made: {existing} is not a folder"
        raise UserError(f"{what} {path} {where}")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise UserError(f"{what} {path} is not writable: cannot create files in {existing} ({exc.strerror})") from None
    return path


def check_output_file(path: str | Path, what: str) -> Path:
    """UserError unless a file can be written at ``path`` (its folder as in check_output_dir)."""
    path = check_output_path(path, what, thing="file")
    if path.is_dir():
        raise UserError(f"{what} {path} is a folder, not a file")
    check_output_dir(path.parent, f"{what} {path}: the folder")
    return path


# ---------------------------------------------------------------- names and paths

NAME = re.compile(r"^[A-Za-z0-9_.-]+$")
"""What a scene, camera or experiment name may hold: it becomes a folder name."""


def check_name(name: str, what: str) -> str:
    """A scene, camera or experiment name is used as a folder name: letters, digits, ``_ . -``,
    and not ``.`` or ``..``. Raises UserError naming ``what``."""
    if not isinstance(name, str) or not NAME.match(name) or name in (".", ".."):
        raise UserError(
            f"{what}: {name!r} is not a valid name (letters, digits, '_', '.', '-'; not '.' or '..'): "
            "it becomes a folder name"
        )
    return name


def contained(root: Path, path: Path) -> Path:
    """``path``, after checking that it lies inside ``root`` (no name may lead a write outside)."""
    resolved = Path(path).resolve()
    if not resolved.is_relative_to(Path(root).resolve()):
        raise UserError(f"refusing to write {path}: it lies outside the output folder {root}")
    return Path(path)
