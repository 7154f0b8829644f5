"""A stacking episode as pictures, and `rfrl render jaco`."""

from __future__ import annotations

import pytest
from PIL import Image

from rfrl.cli import main
from rfrl.envs.jaco.episode_render import render_episode, stacking_frames


def test_key_frames_and_captions_of_an_episode():
    frames, captions = stacking_frames("AD", width=48, height=36)
    assert len(frames) == len(captions) == 1 + 2 * 3
    assert captions[0] == "start" and captions[1:4] == ["grasp A", "carry A", "A"]
    assert captions[-1] == "A (fell)"  # D directly on A topples
    assert all(f.shape == (36, 48, 3) for f in frames)
    assert (frames[1] != frames[0]).any()  # the arm moved


def test_png_strip_and_gif(tmp_path):
    strip = render_episode(tmp_path / "a.png", "A", width=40, height=30, columns=2)
    with Image.open(strip) as image:
        assert image.size == (2 * 40, 2 * 30)  # 4 frames in rows of 2
    gif = render_episode(tmp_path / "a.gif", "A", width=40, height=30)
    with Image.open(gif) as image:
        assert image.n_frames > 60  # a frame every 0.1 s of a 9 s pick-and-place (still frames merge)


def test_bad_requests_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match=".png or .gif"):
        render_episode(tmp_path / "a.jpg")
    with pytest.raises(ValueError, match="appears twice"):
        stacking_frames("AA")


def test_cli_render_jaco(tmp_path, capsys):
    out = tmp_path / "stack.png"
    assert main(["render", "jaco", "--out", str(out), "--order", "B"]) == 0
    assert out.is_file() and "wrote" in capsys.readouterr().out
    assert main(["render", "jaco", "--out", str(tmp_path / "x.bmp")]) == 2
