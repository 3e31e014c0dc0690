"""`aobench new-method NAME`: write a working method folder (wrapper, shader, contract test)."""

from __future__ import annotations

import re
from operator import methodcaller
from pathlib import Path
from string import Template

from aobench.errors import UserError
from aobench.fileio import atomic_write

_HERE = Path(__file__).parent
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def new_method(name: str, directory: str | Path) -> Path:
    """Create ``directory/name/`` with ``__init__.py``, ``name.frag.glsl`` and ``test_name.py``."""
    if not _NAME.match(name):
        raise UserError(
            f"method name {name!r} must be lower case letters, digits and underscores, starting with a letter"
        )
    folder = Path(directory) / name
    if folder.exists():
        raise UserError(f"{folder} already exists; choose another name or --dir")
    class_name = "".join(part.capitalize() for part in name.split("_")) + "Method"
    values = {"name": name, "class_name": class_name}
    files = {
        "__init__.py": "skeleton_method.py.tmpl",
        f"{name}.frag.glsl": "skeleton_shader.frag.glsl.tmpl",
        f"test_{name}.py": "skeleton_test.py.tmpl",
    }
    folder.mkdir(parents=True)
    for target, template in files.items():
        data = Template((_HERE / template).read_text()).substitute(values).encode()
        atomic_write(folder / target, methodcaller("write", data))
    return folder
