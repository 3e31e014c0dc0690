"""The reference check (aobench/reference/verify.py; docs/definition.md, "Checking a reference"):
per-pixel and image-wide tests of one reference against another, on real Mitsuba references of a
shipped scene at 64 x 48 (the groove: every hit pixel is sampled, about 0.3 s a reference)."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from aobench.definition import AODefinition
from aobench.errors import UserError
from aobench.reference import save_reference, trace_reference
from aobench.reference.verify import IMAGE_ALPHA, Estimate, compare_reference_files, per_pixel_test, verify_reference
from aobench.scene import load_scene

TARGET = 0.004  # mean standard error: about 40 passes of 8 samples on the groove


@pytest.fixture(scope="module")
def groove(scene_dir):
    scene = load_scene(scene_dir / "groove.yaml")
    camera = dataclasses.replace(scene.camera(), resolution=(64, 48))

    def trace(seed: int, radius: float = 1.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return trace_reference(
                scene, camera, AODefinition(radius, "linear", "uniform"), target_stderr=TARGET, seed=seed
            )

    return scene, trace


@pytest.fixture(scope="module")
def base(groove):
    return groove[1](0)


def test_a_two_percent_radius_fails_image_wide_though_every_pixel_accepts(groove, base):
    """A reference of radius 1.02 against one of radius 1 (other seed): the per-pixel Sidak test alone
    passes it (measured 99.94% of pixels accept, 99.75% needed: a 2% radius moves each pixel by far
    less than its noise), the image-wide tests flag it far beyond their level (measured mean-difference
    z +8.6, chi-square p 1e-17), so the verdict fails."""
    wider = groove[1](1, radius=1.02)
    alone = per_pixel_test(Estimate.of(base), Estimate.of(wider))
    assert alone["passed"] and alone["accepted_fraction"] >= 0.9975
    v = verify_reference(base, wider)
    assert v["per_pixel_passed"] and v["accepted_fraction"] == alone["accepted_fraction"]
    assert v["mean_z"] > 5 and v["mean_p"] < 1e-6  # a larger R occludes more: a reads above b
    assert v["chi2_p"] < 1e-6 and v["chi2"] > v["chi2_pixels"]
    assert not v["mean_passed"] and not v["chi2_passed"] and not v["passed"]


def test_a_seed_change_passes_every_test(groove):
    """Five independent pairs of seeds (10 and 11, ..., 18 and 19) all pass all three tests.

    Size: each image-wide test runs at IMAGE_ALPHA = 0.001, so a correct pair fails one of them with
    probability at most 0.002 and the per-pixel test, at alpha 0.01 and a 99.75% quorum, far less;
    five pairs fail by chance with probability about 1%. Measured on independent pairs at this size
    (30 of the groove, 100 of sphere_on_plane, 60 of cornell): the mean-difference z has a spread of
    0.84, 0.98 and 0.95 (nominal 1), the chi-square, standardised, a mean of -0.59, -0.57 and +0.10
    (nominal 0), and one of the 190 pairs failed a test (cornell, p 9e-4, as the level expects). The
    seeds are fixed, so the test is deterministic; its outcome for these seeds was checked with every
    p above 0.01 (asserted: a margin of ten times the level, so that it checks the statistics'
    calibration and not only their luck)."""
    trace = groove[1]
    for seed in range(10, 20, 2):
        v = verify_reference(trace(seed), trace(seed + 1))
        assert v["passed"], (seed, v)
        assert v["mean_p"] > 10 * IMAGE_ALPHA and v["chi2_p"] > 10 * IMAGE_ALPHA, (seed, v)
        assert v["chi2_pixels"] > 0.5 * v["image_pixels"]  # most groove pixels have a measured variance
        assert 0.8 < v["z_rms"] < 1.2  # calibrated z: spread 1 (raw z, floors included, read 0.76)


def test_compare_two_stored_references(groove, base, tmp_path):
    """compare_reference_files: two files of one definition and resolution give the verdict of
    verify_reference on their arrays (the stored passes recognise the Jeffreys floors, so the
    chi-square keeps the same pixels); a different definition or resolution is refused with one
    message naming both files."""
    scene, trace = groove
    other = trace(1)
    a, b = save_reference(tmp_path / "a.npz", base, scene), save_reference(tmp_path / "b.npz", other, scene)
    v = compare_reference_files(a, b)
    direct = verify_reference(base, other)
    assert v["passed"] and v["references"] == [str(a), str(b)]
    assert v["chi2_pixels"] == direct["chi2_pixels"] and v["mean_z"] == pytest.approx(direct["mean_z"], rel=1e-6)
    wider = save_reference(tmp_path / "wider.npz", trace(1, radius=1.02), scene)
    with pytest.raises(UserError, match="different definition") as exc:
        compare_reference_files(a, wider)
    assert str(a) in str(exc.value) and str(wider) in str(exc.value)
    small = dataclasses.replace(
        base,
        **{k: getattr(base, k)[:24] for k in ("accessibility", "stderr", "spp", "mask", "certified")},
    )
    half = save_reference(tmp_path / "half.npz", small, scene)
    with pytest.raises(UserError, match=r"64x48 but .*64x24: references of different resolution"):
        compare_reference_files(a, half)


def test_identical_references_pass_and_a_shared_offset_fails(groove, base):
    """A reference against itself reads d = 0 everywhere: every test passes (z 0, chi-square 0). A
    second seed with 0.001 subtracted from every hit pixel (a sixth of a typical pixel's noise)
    fails the mean-difference test (measured z +5.9)."""
    same = verify_reference(base, base)
    assert same["passed"] and same["mean_z"] == 0 and same["chi2"] == 0
    other = groove[1](1)
    assert verify_reference(base, other)["mean_passed"]
    shifted = dataclasses.replace(other, accessibility=(other.accessibility - np.float32(0.001)))
    v = verify_reference(base, shifted)
    assert v["mean_z"] > 4 and not v["mean_passed"] and not v["passed"]


def test_reference_cli_compare(groove, base, tmp_path, capsys):
    """`aobench reference --compare A.npz B.npz` prints the verdict of the three tests (exit 0, the
    verdict is a result) and writes nothing; two references of different definition are refused with
    one message (exit 1), as are a scene or --out beside --compare, and a trace without --out."""
    from aobench.cli import main

    scene, trace = groove
    a = save_reference(tmp_path / "a.npz", base, scene)
    b = save_reference(tmp_path / "b.npz", trace(1), scene)
    wider = save_reference(tmp_path / "wider.npz", trace(1, radius=1.02), scene)
    before = sorted(tmp_path.iterdir())
    assert main(["reference", "--compare", str(a), str(b)]) == 0
    printed = capsys.readouterr().out
    assert (
        printed.startswith(f"compare: {a} against {b}: ")
        and "chi-square" in printed
        and printed.rstrip().endswith("passed")
    )
    assert sorted(tmp_path.iterdir()) == before
    assert main(["reference", "--compare", str(a), str(wider)]) == 1
    err = capsys.readouterr().err
    assert (
        err.startswith("aobench: error: --compare: ") and "different definition" in err and len(err.splitlines()) == 1
    )
    assert main(["reference", "groove", "--compare", str(a), str(b)]) == 1
    assert "--compare takes two reference files" in capsys.readouterr().err
    assert main(["reference", "groove"]) == 1
    assert "needs a scene and --out" in capsys.readouterr().err
