"""A stacking episode of the simulated JACO2 as pictures: a PNG strip or an animated GIF.

:func:`stacking_frames` runs the arm in full mode through pick-and-places of the given order
and takes frames with PyBullet's tiny CPU renderer; :func:`render_episode` writes them as a
captioned PNG strip (a few key frames per placement) or, for a ``.gif`` file, an animation.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from rfrl.envs.block_rules import block_index, stack_name
from rfrl.envs.jaco.planner import Spot
from rfrl.envs.jaco.stacker import TIME_STEPS, BlockStacker

__all__ = ["render_episode", "stacking_frames"]

#: The moments of a pick-and-place a PNG strip shows: (segment, step), -1 = its last step.
_KEY_MOMENTS = (("close", -1), ("across", -1), ("to-ready", -1))
_GIF_FRAME_SECONDS = 0.1  # simulated time between animation frames (played in real time)


class _Recorder:
    """Takes frames of one world during pick-and-places (the ``on_step`` hook)."""

    def __init__(self, robot: BlockStacker, width: int, height: int, every: int | None) -> None:
        self.robot, self.width, self.height, self.every = robot, width, height, every
        self.frames: list[np.ndarray] = [robot.world.render(width, height)]
        self.captions = ["start"]
        self.block = ""
        self.lengths: dict[str, int] = {}
        self.count = 0

    def placing(self, block: int) -> None:
        """Announces the next placement (its plan gives the key moments)."""
        robot = self.robot
        lay = robot.layout
        plan = robot.world.planner.pick_and_place(Spot(lay.start(block), 0), Spot(lay.target, len(robot.stack)))
        self.lengths = {seg.name: seg.steps for seg in plan}
        self.block = stack_name([block])

    def __call__(self, segment: str, k: int) -> None:
        self.count += 1
        if self.every is not None:
            if self.count % self.every == 0:
                self.take(f"placing {self.block}")
            return
        for seg, at in _KEY_MOMENTS:
            if segment == seg and k == (self.lengths[seg] if at == -1 else at):
                self.take({"close": f"grasp {self.block}", "across": f"carry {self.block}"}.get(seg, ""))

    def take(self, caption: str) -> None:
        self.frames.append(self.robot.world.render(self.width, self.height))
        self.captions.append(caption)


def stacking_frames(order: Sequence[str | int] = "ABCD", *, width: int = 240, height: int = 180,
                    every: int | None = None) -> tuple[list[np.ndarray], list[str]]:
    """Frames of the arm stacking ``order`` (full mode), with a caption each.

    Keyword Args:
        width: frame width in pixels.
        height: frame height in pixels.
        every: take a frame every ``every`` physics steps (for animations); ``None`` takes the
            key moments of each placement (grasped, carried over the target, back at ready).

    Raises:
        ValueError: an unknown or repeated block.
    """
    blocks = [block_index(b) for b in order]
    if len(set(blocks)) != len(blocks):
        raise ValueError(f"a block appears twice in the order {stack_name(blocks)}")
    if width < 16 or height < 16:
        raise ValueError(f"frames must be at least 16x16 pixels, got {width}x{height}")
    if every is not None and every < 1:
        raise ValueError(f"every must be >= 1 physics step, got {every}")
    robot = BlockStacker(mode="full")
    try:
        recorder = _Recorder(robot, width, height, every)
        for b in blocks:
            recorder.placing(b)
            outcome = robot.place(b, on_step=recorder)
            if every is None:
                recorder.captions[-1] = stack_name(outcome.stack) + (" (fell)" if outcome.failure else "")
    finally:
        robot.close()
    return recorder.frames, recorder.captions


def _captioned(frame: np.ndarray, caption: str) -> Image.Image:
    image = Image.fromarray(frame)
    if caption:
        draw = ImageDraw.Draw(image)
        draw.rectangle([0, 0, 7 * len(caption) + 6, 14], fill=(255, 255, 255))
        draw.text((3, 2), caption, fill=(0, 0, 0))
    return image


def render_episode(out: str | Path, order: Sequence[str | int] = "ABCD", *, width: int = 240,
                   height: int = 180, columns: int = 7) -> Path:
    """Writes a stacking episode to ``out``: a PNG strip of key frames (``columns`` a row), or
    an animated GIF (a frame every 0.1 simulated seconds, played in real time) if ``out`` ends
    in ``.gif``; returns the path.

    Raises:
        ValueError: an unsupported file type, an unknown or repeated block.
    """
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in (".png", ".gif"):
        raise ValueError(f"rfrl render jaco writes .png or .gif files, got {path.name!r}")
    if columns < 1:
        raise ValueError(f"columns must be >= 1, got {columns}")
    if suffix == ".gif":
        every = max(1, round(_GIF_FRAME_SECONDS / TIME_STEPS["full"]))
        frames, captions = stacking_frames(order, width=width, height=height, every=every)
        images = [_captioned(f, c) for f, c in zip(frames, captions)]
        images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 * _GIF_FRAME_SECONDS), loop=0)
        return path
    frames, captions = stacking_frames(order, width=width, height=height)
    rows = -(-len(frames) // columns)
    sheet = Image.new("RGB", (columns * width, rows * height), (255, 255, 255))
    for i, (frame, caption) in enumerate(zip(frames, captions)):
        sheet.paste(_captioned(frame, caption), ((i % columns) * width, (i // columns) * height))
    sheet.save(path)
    return path
