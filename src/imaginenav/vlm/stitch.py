"""Stitch option views into one labelled grid image, as the paper feeds its VLM (appendix A.1).

Each tile gets a header strip: the label's first word (the option number) in a large font, the rest
of the label (the relative pose) in a smaller one. The run report reuses the same picture with the
chosen tile framed (``highlight``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from imaginenav.core.geometry import RelativePose, wrap_angle

__all__ = ["StitchError", "stitch_options", "format_pose_label", "pose_numbers", "tile_layout", "header_height"]

_BACKGROUND = (24, 24, 24)
_HEADER = (0, 0, 0)
_TEXT = (255, 255, 255)
_NUMBER = (255, 220, 0)
_HIGHLIGHT = (255, 40, 40)
_GAP = 4
"""Pixels of background between tiles, so the model sees where one view ends."""


class StitchError(ValueError):
    """Images or labels that cannot be stitched (the message names the problem)."""


def pose_numbers(pose: RelativePose) -> tuple[float, float, float]:
    """(dx, dy, theta in degrees wrapped to (-180, 180]) rounded for display, without a "-0"."""
    theta_deg = math.degrees(wrap_angle(pose.theta))
    return round(pose.dx, 2) + 0.0, round(pose.dy, 2) + 0.0, round(theta_deg) + 0.0


def format_pose_label(number: int, pose: RelativePose) -> str:
    """``"1  (dx +0.40, dy 2.10 m, +15°)"``: option number, then the pose (theta in degrees, CCW +)."""
    dx, dy, theta = pose_numbers(pose)
    return f"{number}  (dx {dx:+.2f}, dy {dy:.2f} m, {theta:+.0f}°)"


def header_height(tile_height: int) -> int:
    """Height in pixels of the label strip above a tile of ``tile_height`` rows."""
    return max(18, int(round(tile_height * 0.14)))


def tile_layout(num_images: int, columns: int, tile: tuple[int, int]) -> dict[str, int]:
    """Grid geometry: rows, columns, tile and header sizes, and the stitched (width, height)."""
    if columns < 1:
        raise StitchError(f"columns must be at least 1, got {columns}")
    cols = min(columns, num_images)
    rows = math.ceil(num_images / cols)
    tile_w, tile_h = tile
    head = header_height(tile_h)
    return {
        "rows": rows,
        "columns": cols,
        "tile_width": tile_w,
        "tile_height": tile_h,
        "header_height": head,
        "width": cols * tile_w + (cols + 1) * _GAP,
        "height": rows * (tile_h + head) + (rows + 1) * _GAP,
    }


@functools.lru_cache(maxsize=16)
def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError, ImportError):  # Pillow built without FreeType: fixed bitmap font.
        return ImageFont.load_default()


def _to_pil(image: np.ndarray | Image.Image, index: int) -> Image.Image:
    if isinstance(image, Image.Image):
        return image.convert("RGB")
    array = np.asarray(image)
    if array.ndim == 2:
        array = np.repeat(array[:, :, None], 3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4):
        raise StitchError(f"image {index} has shape {array.shape}; expected (H, W, 3) or (H, W, 4)")
    if array.shape[0] == 0 or array.shape[1] == 0:
        raise StitchError(f"image {index} is empty (shape {array.shape})")
    if array.dtype != np.uint8:
        if np.issubdtype(array.dtype, np.floating) and float(np.nanmax(array)) <= 1.0:
            array = np.nan_to_num(array) * 255.0
        array = np.clip(np.nan_to_num(array), 0, 255).astype(np.uint8)
    return Image.fromarray(np.ascontiguousarray(array[:, :, :3]), mode="RGB")


def stitch_options(
    images: Sequence[np.ndarray | Image.Image],
    labels: Sequence[str],
    *,
    columns: int = 3,
    tile: tuple[int, int] | None = None,
    highlight: int | None = None,
) -> np.ndarray:
    """One (H, W, 3) uint8 grid of ``images``, each under a header strip with its label.

    ``tile`` is the (width, height) every image is resized to; None keeps the first image's size.
    A label's first word is drawn large (the option number), the rest small. ``highlight`` (0-based)
    frames that tile in red. Grid geometry is :func:`tile_layout`'s.
    """
    if len(images) == 0:
        raise StitchError("no images to stitch")
    if len(labels) != len(images):
        raise StitchError(f"{len(images)} images but {len(labels)} labels")
    if highlight is not None and not 0 <= highlight < len(images):
        raise StitchError(f"highlight {highlight} is not an image index (0..{len(images) - 1})")
    pil_images = [_to_pil(image, index) for index, image in enumerate(images)]
    if tile is None:
        tile = pil_images[0].size
    tile = (int(tile[0]), int(tile[1]))
    if tile[0] < 1 or tile[1] < 1:
        raise StitchError(f"tile size must be positive, got {tile}")
    layout = tile_layout(len(pil_images), columns, tile)
    tile_w, tile_h, head = layout["tile_width"], layout["tile_height"], layout["header_height"]

    canvas = Image.new("RGB", (layout["width"], layout["height"]), _BACKGROUND)
    draw = ImageDraw.Draw(canvas)
    big = _font(max(10, int(head * 0.85)))
    small = _font(max(8, int(head * 0.5)))
    for index, (image, label) in enumerate(zip(pil_images, labels)):
        row, col = divmod(index, layout["columns"])
        left = _GAP + col * (tile_w + _GAP)
        top = _GAP + row * (tile_h + head + _GAP)
        if image.size != tile:
            image = image.resize(tile, Image.Resampling.BILINEAR)
        # Drawn on its own strip so a long label is clipped at the tile's edge, not spilled over.
        header = Image.new("RGB", (tile_w, head), _HEADER)
        header_draw = ImageDraw.Draw(header)
        number, _, rest = str(label).strip().partition(" ")
        number_box = header_draw.textbbox((0, 0), number, font=big)
        number_h = number_box[3] - number_box[1]
        header_draw.text((4, (head - number_h) / 2 - number_box[1]), number, font=big, fill=_NUMBER)
        rest = rest.strip()
        if rest:
            rest_box = header_draw.textbbox((0, 0), rest, font=small)
            rest_h = rest_box[3] - rest_box[1]
            x = 4 + (number_box[2] - number_box[0]) + max(6, head // 3)
            header_draw.text((x, (head - rest_h) / 2 - rest_box[1]), rest, font=small, fill=_TEXT)
        canvas.paste(header, (left, top))
        canvas.paste(image, (left, top + head))
        if index == highlight:
            width = max(3, tile_h // 40)
            draw.rectangle([left, top, left + tile_w - 1, top + head + tile_h - 1], outline=_HIGHLIGHT, width=width)
    return np.asarray(canvas, dtype=np.uint8).copy()
