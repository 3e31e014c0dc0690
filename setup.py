"""The wheel's package list, found instead of listed: a new folder under aobench/ or methods/ (a method is one
folder, docs/plugins.md) ships without an edit here or in pyproject.toml, which holds everything else.

setuptools' own discovery (`[tool.setuptools.packages.find]`) names a package by its folder, so it would find
the built-in methods as `methods.*`; they ship as `aobench_methods.*` (the `package-dir` mapping in
pyproject.toml), so their folders are found inside methods/ and named under `aobench_methods` here.
"""

from __future__ import annotations

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

# scenes/, experiments/ and schemas/ hold data, not modules: mapped folders (pyproject.toml, package-dir)
SHIPPED = ["aobench.shipped.scenes", "aobench.shipped.experiments", "aobench.shipped.schemas"]


def _packages() -> list[str]:
    aobench = find_packages(include=["aobench", "aobench.*"])
    methods = ["aobench_methods", *(f"aobench_methods.{p}" for p in find_packages("methods"))]
    return [*aobench, *methods, *SHIPPED]


def _is_test(module: str) -> bool:
    return module == "conftest" or module.startswith("test_")


class BuildPyWithoutTests(build_py):
    """Leaves out the tests kept beside their methods (methods/<name>/test_<name>.py, methods/conftest.py):
    they import the checkout's tests/ helpers, which the wheel does not carry."""

    def find_package_modules(self, package, package_dir):
        return [m for m in super().find_package_modules(package, package_dir) if not _is_test(m[1])]


setup(packages=_packages(), cmdclass={"build_py": BuildPyWithoutTests})
