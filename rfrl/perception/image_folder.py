"""A local miniImageNet-style image folder (one subfolder of images per class) as a few-shot split.

miniImageNet cannot be downloaded here; with a local copy (``root/n01532829/*.jpg``, ...)
:func:`load_image_folder` gives the same :class:`~rfrl.perception.dataset.FewShotSplit` that
the rendered data uses (one view per image), so the training recipe and the evaluation run
on it unchanged. Images are centre-cropped to a square and resized (area averaging) to
``image_size``. Files are read with Pillow when it is installed, otherwise with matplotlib
(PNG only).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from rfrl.perception.dataset import FewShotSplit

__all__ = ["IMAGE_EXTENSIONS", "load_image_folder", "read_image"]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp")


def read_image(path: str | Path, image_size: int) -> np.ndarray:
    """``[image_size, image_size, 3]`` uint8: one image file, centre-cropped and resized."""
    path = Path(path)
    try:
        from PIL import Image

        with Image.open(path) as im:
            arr = np.asarray(im.convert("RGB"), dtype=np.float32) / 255.0
    except ImportError:  # pragma: no cover - depends on the environment
        if path.suffix.lower() != ".png":
            raise ValueError(f"{path}: reading {path.suffix} files needs Pillow (pip install pillow); PNG works without") from None
        import matplotlib.image as mpimg

        arr = np.asarray(mpimg.imread(path), dtype=np.float32)
    except OSError as err:
        raise ValueError(f"{path} is not a readable image: {err}") from err
    if arr.ndim == 2:
        arr = np.repeat(arr[..., None], 3, axis=-1)
    arr = arr[..., :3]
    h, w = arr.shape[:2]
    side = min(h, w)
    top, left = (h - side) // 2, (w - side) // 2
    t = torch.from_numpy(np.ascontiguousarray(arr[top : top + side, left : left + side])).permute(2, 0, 1)[None]
    t = F.interpolate(t, size=(image_size, image_size), mode="area" if side >= image_size else "bilinear")
    return (t[0].permute(1, 2, 0).clamp(0, 1).numpy() * 255).round().astype(np.uint8)


def load_image_folder(root: str | Path, *, image_size: int, per_class: int | None = None) -> FewShotSplit:
    """Reads ``root/CLASS/IMAGE`` files into a split (classes and files in sorted order).

    Args:
        root: the folder holding one subfolder per class.

    Keyword Args:
        image_size: side of the square images produced.
        per_class: images kept per class (default: as many as the smallest class has).

    Raises:
        FileNotFoundError: ``root`` is not a folder.
        ValueError: fewer than two classes, a class without images, or with fewer than ``per_class``.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"image folder {str(root)!r} does not exist")
    classes = sorted(d for d in root.iterdir() if d.is_dir())
    files = {d.name: sorted(f for f in d.iterdir() if f.suffix.lower() in IMAGE_EXTENSIONS) for d in classes}
    if len(files) < 2:
        raise ValueError(f"{root} holds {len(files)} class folders; a few-shot split needs at least 2")
    empty = [name for name, fs in files.items() if not fs]
    if empty:
        raise ValueError(f"{root}: class folders without images ({', '.join(IMAGE_EXTENSIONS)}): {empty}")
    smallest = min(len(fs) for fs in files.values())
    n = smallest if per_class is None else per_class
    short = {name: len(fs) for name, fs in files.items() if len(fs) < n}
    if short:
        raise ValueError(f"{root}: per_class={n} but these classes have fewer images: {short}")
    images = np.stack([np.stack([read_image(f, image_size) for f in fs[:n]]) for fs in files.values()])
    return FewShotSplit(tuple(files), images[:, :, None], np.empty((0, image_size, image_size, 3), dtype=np.uint8))
