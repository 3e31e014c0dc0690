"""Find a libLLVM >= 16 for drjit's llvm backend.

drjit 1.5 aborts the whole process ("Cannot select: fminimum") when it loads LLVM 15,
which is Debian bookworm's default (README.md, "Why libLLVM 19"). This module only uses the
standard library so the Makefile can run it with the system Python before any
virtual environment exists: ``python3 aobench/runtime/llvm.py --check``.
"""

from __future__ import annotations

import glob
import os
import re
import sys

MIN_LLVM_MAJOR = 16
INSTALL_HINT = "install Debian's libllvm19 (as root: apt-get install libllvm19)"

_SEARCH_DIRS = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib64",
    "/usr/lib",
    "/usr/local/lib",
    "/opt/homebrew/opt/llvm/lib",
    "/usr/local/opt/llvm/lib",
)


def llvm_major(path: str) -> int | None:
    """Major version read from a libLLVM file name (libLLVM-19.so, libLLVM.so.19.1, libLLVM-14.0.6.so.1)."""
    name = os.path.basename(path)
    m = re.match(r"libLLVM-(\d+)", name) or re.match(r"libLLVM\.so\.(\d+)", name)
    if m:
        return int(m.group(1))
    m = re.match(r"libLLVM\.(\d+)\.dylib", name)
    return int(m.group(1)) if m else None


def _candidates() -> list[str]:
    found: list[str] = []
    for d in _SEARCH_DIRS:
        for pattern in ("libLLVM-*.so*", "libLLVM.so.*", "libLLVM*.dylib"):
            found.extend(glob.glob(os.path.join(d, pattern)))
        found.extend(glob.glob(os.path.join(d, "llvm-*", "lib", "libLLVM*.so*")))
    return found


def find_libllvm() -> str | None:
    """Path of the newest libLLVM >= 16 on this machine, or None.

    An explicit ``DRJIT_LIBLLVM_PATH`` wins when it names an existing file of a usable version.
    """
    explicit = os.environ.get("DRJIT_LIBLLVM_PATH")
    if explicit and os.path.isfile(explicit):
        major = llvm_major(explicit)
        if major is None or major >= MIN_LLVM_MAJOR:
            return explicit
    usable = [(llvm_major(p) or 0, p) for p in _candidates()]
    usable = [(v, p) for v, p in usable if v >= MIN_LLVM_MAJOR]
    if not usable:
        return None
    # newest major first; among equal majors prefer the shortest (unversioned) name
    usable.sort(key=lambda vp: (-vp[0], len(vp[1])))
    return usable[0][1]


def main(argv: list[str]) -> int:
    path = find_libllvm()
    if path:
        if "--check" not in argv:
            print(path)
        return 0
    print(f"aobench: no libLLVM >= {MIN_LLVM_MAJOR} found; {INSTALL_HINT}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
