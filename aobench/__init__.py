"""aobench: a comparative research benchmark suite for ambient occlusion.

The package root stays light (no GL, no Mitsuba at import time); import the
stage you need: :mod:`aobench.scene`, :mod:`aobench.gbuffer`, :mod:`aobench.methods`.
"""

__version__ = "0.1.0"


def run(source, out=None, *, report=False, **options):
    """Run an experiment (YAML path or dict); ``(table, run_dir)``. See :func:`aobench.experiment.run`
    for the options (``progress=None``: a bar only when stderr is a terminal, by default). ``report``:
    write report.md and report.html into the run folder at the end, as ``aobench run`` does unless
    ``--no-report``; off by default here, since a script mostly wants the table (docs/cli.md, "Python API")."""
    from aobench.experiment import run as _run

    result = _run(source, out, **options)
    if report and result.run_dir is not None:  # this facade is the top layer: the run itself never reports
        from aobench.report.cli import report_after_run

        report_after_run(result.run_dir, options.get("progress"))
    return result


def load(run_dir):
    """The results table (pandas) of a run folder, as ``run`` returned it: results.parquet, or for a run
    that did not finish the rows of rows.jsonl. ``run_dir`` may name an experiment's folder
    (``results/default``) or its ``latest`` pointer: the run that finished last in it (docs/experiments.md,
    "The latest run"). A UserError when ``run_dir`` is no run folder."""
    from aobench.results.folder import read_manifest, read_results, resolve_run_folder

    run_dir = resolve_run_folder(run_dir)
    manifest = read_manifest(run_dir)
    return read_results(run_dir, tuple(manifest.get("metrics") or ()))[0]
