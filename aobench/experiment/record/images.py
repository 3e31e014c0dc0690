"""The run folder's images: copies of store entries (each run's output and its FLIP map, each view's
references and height-field references), named by the run folder's layout (aobench/results/layout.py),
the names the report reads them by."""

from __future__ import annotations

from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING

from aobench.fileio import atomic_write
from aobench.results import contained, layout

if TYPE_CHECKING:
    from aobench.definition import AODefinition
    from aobench.experiment.plan import MethodJob, Plan, ReferenceJob


class RunImages:
    """The run folder's copies of store entries, under ``images/`` (docs/experiments.md, "The run folder"). Each
    folder is checked to lie inside the run folder once, not each file: resolving every path was a
    tenth of a cached rerun, and a file name is one component that atomic_write replaces (never
    writing through a link there). ``copies`` lists every file copied as (kind, key, suffix, the run
    folder's path); with no ``run_dir`` nothing is written and ``copies`` is what would be (a replay
    record's, aobench/experiment/record/replay.py), and ``encoded`` says whether a preview had to be encoded
    from an entry's arrays rather than copied."""

    def __init__(self, plan: Plan, run_dir: Path | None) -> None:
        self.plan = plan
        self.run_dir = run_dir
        self.folders: dict[PurePosixPath, Path] = {}
        self.copies: list[tuple[str, str, str, str]] = []
        self.encoded = False
        self.varying: dict[str, list[str]] = {}  # per pipeline: the parameters its image names show

    def stem(self, job: MethodJob) -> str:
        """The run folder's stem of a method run's image: the method, the settings that vary among the
        run's settings of it, the key (results/layout.py run_image_stem; docs/experiments.md, "Image names")."""
        varying = self.varying.get(job.method)
        if varying is None:
            siblings = (self.plan.methods.get(job.method) or {}).get("settings") or [job.row_params]
            varying = self.varying[job.method] = layout.varying_params(siblings)
        settings = layout.image_settings(job.row_params or job.params, [], varying)
        return layout.run_image_stem(job.view.folder, job.method, job.key, settings)

    def copy(self, kind: str, key: str, stem: str | PurePosixPath, entry=None) -> str | None:
        """Copy a checked store entry's arrays into the run folder as ``stem``.npz and, for an image
        (not a score's FLIP map), its PNG preview; the run folder's relative path of the .npz, or None
        when the entry is not intact. ``entry``: the entry already read and checked (a cached run's),
        so it is not read again."""
        from aobench.output import write_accessibility

        store = self.plan.store
        if entry is None:  # copied as bytes: decoded only to encode a preview
            entry = store.get(kind, key, decode=False)
        if entry is None or entry.npz is None:
            return None
        stem = PurePosixPath(stem)
        name, png = PurePosixPath(layout.npz(str(stem))), PurePosixPath(layout.preview(str(stem)))
        self.copies.append((kind, key, ".npz", name.as_posix()))
        if entry.preview is not None:
            self.copies.append((kind, key, ".png", png.as_posix()))
        elif kind != "score":
            self.encoded = True
        if self.run_dir is None:
            return name.as_posix()
        if stem.parent not in self.folders:
            self.folders[stem.parent] = contained(self.run_dir, self.run_dir / stem.parent)
        folder = self.folders[stem.parent]
        atomic_write(folder / name.name, lambda fh: fh.write(entry.npz))
        if entry.preview is not None:  # the store's checked preview: bytes copied, not encoded again
            atomic_write(folder / png.name, lambda fh: fh.write(entry.preview))
        elif kind != "score":  # an image stored before previews were: encoded from its arrays
            decoded = store.get(kind, key)
            if decoded is not None and "accessibility" in decoded.arrays:
                write_accessibility(folder / png.name, decoded.arrays["accessibility"], {})
        return name.as_posix()

    def run(self, job: MethodJob, stored=None) -> str | None:
        """Copy a run's image and its score's FLIP map into the run folder; ``stored``: the (run, score)
        entries ``_cached`` has read and checked, else they are read here."""
        run, score = stored or (None, None)
        name = self.copy("run", job.key, self.stem(job), run)
        if name is not None:  # the score's FLIP map, for the report's grid (a score stored without one: none)
            self.copy("score", job.score_key, layout.flip_map_file(name)[: -len(".npz")], score)
        return name

    def views(self, reference_errors: dict[str, str]) -> None:
        """Copy each view's references and height-field references (those that did not fail)."""
        plan = self.plan
        heightfields = {j.heightfield["key"]: j for j in plan.runs if j.heightfield}  # per view and definition
        for key, job in heightfields.items():
            self.copy("heightfield", key, _reference_stem(layout.HEIGHTFIELD, job.view.folder, job.definition, plan))
        for ref in plan.references:
            if ref.key not in reference_errors:
                self.copy(
                    "reference", ref.key, _reference_stem(layout.REFERENCE, ref.view.folder, ref.definition, plan)
                )


def reference_name(ref: ReferenceJob, plan: Plan) -> str:
    """The run folder's name of a view's reference (results/layout.py definition_name), no folder or suffix."""
    d = ref.definition
    return layout.definition_name(layout.REFERENCE, d.radius, d.falloff, d.weighting, d == plan.definition)


def _reference_stem(kind: str, view: str, d: AODefinition, plan: Plan) -> str:
    return layout.reference_stem(kind, view, d.radius, d.falloff, d.weighting, d == plan.definition)
