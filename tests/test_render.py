"""``puppy render``: a logged simulated run shown by MuJoCo's offscreen renderer."""

import numpy as np
import pytest
from PIL import Image

from conftest import assert_one_line_error, puppy


@pytest.fixture(scope="module")
def walked(tmp_path_factory):
    out = tmp_path_factory.mktemp("render") / "ds"
    result = puppy("collect", "sim", "--ground", "styrofoam", "--epochs", "2", "--seed", "5", "--out", out, "--quiet")
    assert result.returncode == 0, result.stderr
    return out


def test_render_writes_a_gif_of_the_run_in_real_time(walked, tmp_path):
    gif = tmp_path / "walk.gif"
    result = puppy("render", walked, "--start", "1", "--seconds", "1", "--fps", "10", "--size", "160x120",
                   "--out", gif)
    assert result.returncode == 0, result.stderr
    with Image.open(gif) as image:
        assert image.size == (160, 120) and image.n_frames == 10
        assert image.info["duration"] == 100
        frames = []
        for k in range(image.n_frames):
            image.seek(k)
            frames.append(np.asarray(image.convert("RGB"), dtype=float))
    # The robot walks: consecutive frames differ, and each shows more than a flat colour.
    assert all(np.abs(a - b).mean() > 0.1 for a, b in zip(frames, frames[1:]))
    assert all(f.std() > 10 for f in frames)


def test_a_still_png_shows_the_robot_in_the_middle(walked, tmp_path):
    png = tmp_path / "still.png"
    assert puppy("render", walked, "--seconds", "0", "--size", "200x150", "--out", png).returncode == 0
    pixels = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    centre, corner = pixels[55:95, 75:125], pixels[110:150, 0:40]
    assert np.abs(centre.mean(axis=(0, 1)) - corner.mean(axis=(0, 1))).max() > 15  # robot, not ground


def test_a_real_run_cannot_be_rendered(tmp_path):
    from puppy_data.runfile import write_run
    from puppy_data.schema import Source
    from signals import make_run

    path = write_run(make_run(1, truth=False, source=Source.REAL), tmp_path / "real.mcap")
    assert_one_line_error(puppy("render", path, "--out", tmp_path / "x.gif"), path, "only simulated runs")
