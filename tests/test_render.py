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


@pytest.mark.parametrize("fps", [20, 15, 7, 50])
def test_frames_keep_the_asked_rate_on_average_each_within_half_a_sample(fps):
    from collect.render import frame_samples, gif_durations_ms

    first, last = 50, 550  # 10 s of samples from 1 s on
    picked = frame_samples(first, last, fps)
    assert len(picked) == 10 * fps and picked[0] == first and picked[-1] < last
    times = np.arange(len(picked)) / fps  # s after the first frame
    assert np.abs((picked - first) / 50 - times).max() <= 0.01 + 1e-12
    durations = gif_durations_ms(len(picked), fps)
    assert all(d % 10 == 0 and d > 0 for d in durations)  # GIF's 10-ms grid
    assert sum(durations) == 10_000  # 10 s of frames play for 10 s
    assert np.abs(np.cumsum(durations) - 1000 * (times + 1 / fps)).max() <= 5


def test_the_default_20_fps_gives_20_frames_a_second_and_more_than_50_is_capped(walked, tmp_path):
    gif = tmp_path / "walk.gif"
    result = puppy("render", walked, "--start", "1", "--seconds", "0.3", "--size", "80x60", "--out", gif)
    assert result.returncode == 0 and result.stderr == "", result.stderr
    with Image.open(gif) as image:
        assert image.n_frames == 6 and image.info["duration"] == 50
    result = puppy("render", walked, "--seconds", "0.1", "--fps", "60", "--size", "80x60", "--out", gif)
    assert result.returncode == 0 and "rendering every sample, at 50 fps" in result.stderr
    with Image.open(gif) as image:
        assert image.n_frames == 5


def test_a_still_png_shows_the_robot_in_the_middle(walked, tmp_path):
    png = tmp_path / "still.png"
    result = puppy("render", walked, "--size", "200x150", "--out", png)
    assert result.returncode == 0 and "1 frame(s)" in result.stdout  # only the frame it shows is rendered
    pixels = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    centre, corner = pixels[55:95, 75:125], pixels[110:150, 0:40]
    assert np.abs(centre.mean(axis=(0, 1)) - corner.mean(axis=(0, 1))).max() > 15  # robot, not ground


def test_a_real_run_cannot_be_rendered(tmp_path):
    from puppy_data.runfile import write_run
    from puppy_data.schema import Source
    from signals import make_run

    path = write_run(make_run(1, truth=False, source=Source.REAL), tmp_path / "real.mcap")
    assert_one_line_error(puppy("render", path, "--out", tmp_path / "x.gif"), path, "only simulated runs")
