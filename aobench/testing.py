"""Helpers for tests of aobench plugins, third-party ones included."""

from __future__ import annotations

from aobench.methods.api import Method
from aobench.methods.contract import check_method


def assert_method_contract(method: type[Method], ctx=None) -> None:
    """Fail (AssertionError listing each broken check) unless ``method`` passes the plugin contract."""
    failed = [c for c in check_method(method, ctx) if not c.passed]
    if failed:
        lines = "\n".join(f"- {c.name}: {c.detail}" for c in failed)
        raise AssertionError(f"method {getattr(method, 'name', method)!r} breaks the plugin contract:\n{lines}")
