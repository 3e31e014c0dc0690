"""A camera that sees nothing gives an all-background result (docs/cli.md, "Conventions"), never a
traceback: the G-buffer, `aobench render` and `aobench preview`.

The scene puts every triangle behind the camera (it looks away from them), so the hit mask is known
to be empty by construction.
"""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest
import yaml

from aobench.cli import main
from aobench.gbuffer import GBufferRenderer
from aobench.scene import scene_from_dict

AWAY = {
    "name": "away",
    # a small sphere 5 units behind the camera, and a wall of 1e6 behind it too: the float64 cut of
    # triangles outside the view (clip_huge_triangles) leaves nothing for GL to draw
    "objects": [
        {"shape": "sphere", "subdivisions": 1},
        {"shape": "plane", "size": [1e6, 1e6], "transform": {"rotate": [90, 0, 0], "translate": [0, 0, -1]}},
    ],
    "cameras": [{"name": "main", "eye": [0, 0, 5], "target": [0, 0, 10], "resolution": [16, 12]}],
}


@pytest.mark.parametrize("objects", [AWAY["objects"][:1], AWAY["objects"][1:], AWAY["objects"]])
def test_the_gbuffer_of_an_empty_view_is_all_background(ctx, objects):
    scene = scene_from_dict({**AWAY, "objects": objects})
    g = GBufferRenderer(ctx).render(scene, scene.camera(), ("view_depth", "view_normal"))
    assert g.mask.shape == (12, 16) and not g.mask.any()
    assert g.view_depth.shape == (12, 16) and np.isnan(g.view_depth).all()
    assert g.view_normal.shape == (12, 16, 3) and np.isnan(g.view_normal).all()


@pytest.fixture
def away_file(tmp_path):
    path = tmp_path / "away.yaml"
    path.write_text(yaml.safe_dump(AWAY))
    return path


@pytest.mark.parametrize("method", ["hbao", "ssao"])
def test_render_of_an_empty_view_writes_all_background_and_warns(away_file, tmp_path, capsys, method):
    npz, png = tmp_path / "a.npz", tmp_path / "a.png"
    assert main(["render", str(away_file), "--method", method, "--out", str(npz)]) == 0
    assert main(["render", str(away_file), "--method", method, "--out", str(png)]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.count("aobench: warning: camera 'main' of scene 'away' sees no geometry: every pixel is background") == 2
    with np.load(npz) as data:
        a = data["accessibility"]
    assert a.shape == (12, 16) and np.isnan(a).all()  # NaN is background (docs/cli.md, "Conventions")
    assert (iio.imread(png)[..., 3] == 0).all()  # alpha 0 on background


def test_preview_of_an_empty_view_writes_black_images_and_warns(away_file, tmp_path, capsys):
    assert main(["preview", str(away_file), "--out", str(tmp_path / "p")]) == 0
    err = capsys.readouterr().err
    assert "sees no geometry" in err and "Traceback" not in err
    for kind in ("depth", "normal"):
        assert not iio.imread(tmp_path / "p" / f"away_main_{kind}.png").any()  # background is black
