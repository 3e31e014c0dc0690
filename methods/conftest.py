"""Each built-in method's test lives beside its method (methods/<name>/test_<name>.py, as `aobench new-method`
writes a plugin's); they share the fixtures of tests/conftest.py (one GL context for the session), named here
because pytest looks for fixtures in the conftest files above a test. Neither ships in the wheel (setup.py).

pytest imports such a test as ``methods.<name>.test_<name>`` (its folder's name, rootdir on sys.path), so a test
imports its method as ``aobench_methods.<name>``, the name the registry discovers it by, never relatively."""

from tests.conftest import _gl_context, ctx, scene_dir

__all__ = ["_gl_context", "ctx", "scene_dir"]
