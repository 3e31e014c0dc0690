"""aobench: a comparative research benchmark suite for ambient occlusion.

The package root stays light (no GL, no Mitsuba at import time); import the
stage you need: :mod:`aobench.scene`, :mod:`aobench.gbuffer`, :mod:`aobench.methods`.
"""

__version__ = "0.1.0"


def run(source, out=None, **options):
    """Run an experiment (YAML path or dict); ``(table, run_dir)``. See :func:`aobench.experiment.run`."""
    from aobench.experiment import run as _run

    return _run(source, out, **options)
