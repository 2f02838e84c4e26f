"""The stitched option grid: layout, tiles placed unchanged, labels drawn, highlight, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from imaginenav.core.geometry import RelativePose
from imaginenav.vlm.stitch import StitchError, format_pose_label, stitch_options, tile_layout


def images(n: int, shape=(48, 64, 3), seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, size=shape, dtype=np.uint8) for _ in range(n)]


def tile_origin(layout: dict, index: int) -> tuple[int, int]:
    """(left, top) of tile ``index``'s image (below its header), from the documented layout."""
    gap = (layout["width"] - layout["columns"] * layout["tile_width"]) // (layout["columns"] + 1)
    row, col = divmod(index, layout["columns"])
    left = gap + col * (layout["tile_width"] + gap)
    top = gap + row * (layout["tile_height"] + layout["header_height"] + gap) + layout["header_height"]
    return left, top


def test_grid_shape_and_tiles_unchanged_at_native_size():
    views = images(6)
    labels = [f"{i + 1}  (dx +0.40, dy 2.10 m, +15°)" for i in range(6)]
    stitched = stitch_options(views, labels, columns=3)
    layout = tile_layout(6, 3, (64, 48))
    assert (layout["rows"], layout["columns"]) == (2, 3)
    assert stitched.shape == (layout["height"], layout["width"], 3) and stitched.dtype == np.uint8
    for index, view in enumerate(views):
        left, top = tile_origin(layout, index)
        assert np.array_equal(stitched[top : top + 48, left : left + 64], view)
    # Headers carry drawn text: bright pixels in the strip above each tile.
    for index in range(6):
        left, top = tile_origin(layout, index)
        header = stitched[top - layout["header_height"] : top, left : left + 64]
        assert header.max() > 200 and (header.max(axis=2) > 200).sum() > 20


def test_labels_differ_so_headers_differ():
    views = [np.zeros((48, 64, 3), np.uint8)] * 2
    stitched = stitch_options(views, ["1  (dx +0.00, dy 1.00 m, +0°)", "2  (dx -1.50, dy 0.20 m, +90°)"])
    layout = tile_layout(2, 3, (64, 48))
    head = layout["header_height"]
    (l0, t0), (l1, t1) = tile_origin(layout, 0), tile_origin(layout, 1)
    assert not np.array_equal(stitched[t0 - head : t0, l0 : l0 + 64], stitched[t1 - head : t1, l1 : l1 + 64])


def test_resize_to_tile_and_pil_inputs_and_partial_last_row():
    views = images(4, shape=(30, 40, 3))
    views[1] = Image.fromarray(views[1])
    stitched = stitch_options(views, [str(i + 1) for i in range(4)], columns=3, tile=(80, 60))
    layout = tile_layout(4, 3, (80, 60))
    assert stitched.shape == (layout["height"], layout["width"], 3)
    left, top = tile_origin(layout, 0)
    resized = np.asarray(Image.fromarray(images(4, shape=(30, 40, 3))[0]).resize((80, 60), Image.Resampling.BILINEAR))
    assert np.array_equal(stitched[top : top + 60, left : left + 80], resized)
    # The empty fifth and sixth cells are plain background.
    left, top = tile_origin(layout, 5)
    assert len(np.unique(stitched[top : top + 60, left : left + 80].reshape(-1, 3), axis=0)) == 1


def test_highlight_frames_only_the_chosen_tile():
    views = [np.zeros((48, 64, 3), np.uint8)] * 6
    labels = [str(i + 1) for i in range(6)]
    plain = stitch_options(views, labels)
    marked = stitch_options(views, labels, highlight=4)
    layout = tile_layout(6, 3, (64, 48))
    differs = np.argwhere(np.any(plain != marked, axis=2))
    left, top = tile_origin(layout, 4)
    top -= layout["header_height"]
    assert differs[:, 0].min() >= top and differs[:, 1].min() >= left
    assert differs[:, 0].max() < top + layout["header_height"] + 48 and differs[:, 1].max() < left + 64
    red = marked[differs[:, 0], differs[:, 1]]
    assert (red[:, 0] > 200).all() and (red[:, 1] < 100).all()


def test_format_pose_label_uses_degrees_ccw():
    pose = RelativePose(dx=0.4, dy=2.1, theta=math.radians(15))
    assert format_pose_label(1, pose) == "1  (dx +0.40, dy 2.10 m, +15°)"
    # No "-0.00", and headings wrapped to (-180, 180].
    assert format_pose_label(2, RelativePose(dx=-0.001, dy=1.0, theta=math.radians(300))) == "2  (dx +0.00, dy 1.00 m, -60°)"


def test_errors_name_the_problem():
    with pytest.raises(StitchError, match="no images"):
        stitch_options([], [])
    with pytest.raises(StitchError, match="2 images but 1 labels"):
        stitch_options(images(2), ["1"])
    with pytest.raises(StitchError, match="image 1 has shape"):
        stitch_options([images(1)[0], np.zeros((4, 4))[..., None]], ["1", "2"])
    with pytest.raises(StitchError, match="highlight 6"):
        stitch_options(images(6), [str(i) for i in range(6)], highlight=6)
    with pytest.raises(StitchError, match="columns"):
        stitch_options(images(2), ["1", "2"], columns=0)
