"""The runtime: class maps at each view's size from one batched forward."""

from __future__ import annotations

import numpy as np
import pytest

from imaginenav.core.categories import UnknownTargetError
from imaginenav.core.types import Intrinsics, View
from imaginenav.perception.segmenter import Segmenter


def _view(size: int) -> View:
    return View(
        rgb=np.random.default_rng(size).integers(0, 255, (size, size, 3), dtype=np.uint8),
        depth=np.full((size, size), 2.0, np.float32),
        intrinsics=Intrinsics.from_hfov(size, size, 79.0),
        camera_to_world=np.eye(4),
    )


def test_one_forward_per_call_and_maps_at_each_views_size(tiny_net) -> None:
    calls = []
    segmenter = Segmenter(tiny_net)
    segmenter.model.register_forward_hook(lambda module, args, out: calls.append(args[0].shape[0]))
    maps = segmenter.segment([_view(64), _view(32), _view(64)])
    assert calls == [3]
    assert [m.shape for m in maps] == [(64, 64), (32, 32), (64, 64)]
    assert all(m.min() >= 0 and m.max() < tiny_net.num_classes for m in maps)


def test_class_index_is_closed_set(tiny_net) -> None:
    segmenter = Segmenter(tiny_net)
    assert segmenter.class_index("chair") == 1 and segmenter.class_index("Bed") == 2
    with pytest.raises(UnknownTargetError, match="closed-set"):
        segmenter.class_index("fridge")
