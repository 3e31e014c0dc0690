"""The training and held-out test views of a study (docs/tuning.md, "Tuning").

Views are named ``scene`` (every view of that scene) or ``scene/camera``. A seeded split assigns
whole scenes to one side, so that two cameras of one scene, which share its geometry and so most of
what a tuned setting adapts to, are never on both sides; ``mix_cameras: true`` splits views instead.
"""

from __future__ import annotations

from typing import Any

from aobench.errors import ConfigError


def _group(view: Any, mix_cameras: bool) -> str:
    """What may not straddle the split: the scene (its content), or with mix_cameras the view itself."""
    return view.folder if mix_cameras else view.scene.content_hash


def seeded_split(groups: list[str], test_fraction: float, seed: int) -> set[str]:
    """The test groups: round(test_fraction x groups) of them (at least one, and one fewer than all),
    drawn by a NumPy generator of ``seed``, so a split is the same on every machine."""
    import numpy as np

    unique = sorted(set(groups))
    n_test = min(max(1, round(test_fraction * len(unique))), len(unique) - 1)
    order = np.random.default_rng(seed).permutation(len(unique))
    return {unique[i] for i in order[:n_test]}


def split_views(views: list, tune, label: str) -> tuple[list, list]:
    """(train views, test views) of ``views`` (the plan's) by the experiment's ``tune:`` section."""
    if tune.train is None:
        from aobench.experiment.plan import SplitSpec

        split = tune.split or SplitSpec()
        groups = [_group(v, tune.mix_cameras) for v in views]
        if len(set(groups)) < 2:
            what = "views" if tune.mix_cameras else "scenes (or set tune.mix_cameras: true)"
            raise ConfigError(f"{label}: tune.split: the experiment needs at least two {what} to hold one out")
        held_out = seeded_split(groups, split.test_fraction, split.seed)
        return [v for v, g in zip(views, groups, strict=True) if g not in held_out], [
            v for v, g in zip(views, groups, strict=True) if g in held_out
        ]
    train = _named(views, tune.train, f"{label}: tune.train")
    test = _named(views, tune.test, f"{label}: tune.test")
    both = [v.label for v in train if v in test]
    if both:
        raise ConfigError(f"{label}: tune.test: view {both[0]} is also a training view")
    if not tune.mix_cameras:
        train_scenes = {_group(v, False): v for v in train}
        for v in test:
            other = train_scenes.get(_group(v, False))
            if other is not None:
                raise ConfigError(
                    f"{label}: tune.test: {v.label} and the training view {other.label} are cameras of one scene "
                    "(set tune.mix_cameras: true to allow it)"
                )
    return train, test


def _named(views: list, names: list[str], where: str) -> list:
    out = []
    for i, name in enumerate(names):
        scene, _, camera = name.partition("/")
        found = [v for v in views if v.scene.name == scene and (not camera or v.camera.name == camera)]
        if not found:
            known = ", ".join(dict.fromkeys(v.label for v in views))
            raise ConfigError(f"{where}[{i}]: no view {name!r} among the experiment's scenes (views: {known})")
        out += [v for v in found if v not in out]
    return out
