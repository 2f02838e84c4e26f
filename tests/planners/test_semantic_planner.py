"""The semantic stand-in planner and the random planner, on hand-made option views."""

from __future__ import annotations

import numpy as np
import pytest

from imaginenav.core.categories import SemanticsRequiredError, UnknownTargetError
from imaginenav.core.errors import PlannerInputError
from imaginenav.core.geometry import RelativePose
from imaginenav.core.protocols import Option, Planner
from imaginenav.core.types import Intrinsics, View
from imaginenav.planners.random_planner import RandomPlanner
from imaginenav.planners.semantic import SemanticPlanner, SemanticPlannerConfig

TABLE = {"chair": 1, "bed": 2, "tv_monitor": 5}
LABELS = SemanticPlannerConfig(semantics="labels")
"""Oracle perception: the options' category channel (the default reads the imagined RGB through the model)."""
INTR = Intrinsics.from_hfov(64, 64, 79.0)


def option(wall_depth: float, chair_pixels: int = 0, category: bool = True) -> Option:
    depth = np.full((64, 64), wall_depth, dtype=np.float32)
    cat = np.zeros((64, 64), dtype=np.int32)
    cat.ravel()[:chair_pixels] = TABLE["chair"]
    view = View(
        rgb=np.zeros((64, 64, 3), np.uint8),
        depth=depth,
        intrinsics=INTR,
        camera_to_world=np.eye(4),
        category=cat if category else None,
    )
    return Option(view=view, pose=RelativePose(0.0, 2.0))


def test_target_pixels_come_first() -> None:
    planner = SemanticPlanner(LABELS, category_table=TABLE)
    assert isinstance(planner, Planner)
    options = [option(5.0), option(1.0, chair_pixels=200), option(2.0, chair_pixels=120), option(4.0, chair_pixels=10)]
    decision = planner.choose("chair", options)
    assert decision.choice == 1
    assert decision.raw["rule"] == "target" and decision.raw["target_pixels"] == [0, 200, 120, 10]
    assert "200 pixels" in decision.reason and "chair" in decision.reason


def test_free_space_when_no_target_above_threshold() -> None:
    planner = SemanticPlanner(LABELS, category_table=TABLE)
    options = [option(1.5), option(4.0, chair_pixels=10), option(2.5), option(4.0)]
    decision = planner.choose("chair", options)
    # Options 1 and 3 are equally open; the tie goes to the lower index. 10 pixels is under the threshold.
    assert decision.choice == 1 and decision.raw["rule"] == "free_space"
    assert decision.raw["free_space_m"] == pytest.approx([1.5, 4.0, 2.5, 4.0])
    assert "4.00 m" in decision.reason


def test_free_space_reads_the_horizon_band_and_counts_max_range_as_far() -> None:
    planner = SemanticPlanner(LABELS, category_table=TABLE)
    open_door = option(1.0)
    open_door.view.depth[:, 20:44] = 5.0  # a 24-column opening at max range: "too far", counted as far
    low_clutter = option(4.0)
    low_clutter.view.depth[50:, :] = 0.6  # clutter below the band does not block the view ahead
    assert planner.free_space(open_door.view) == pytest.approx((40 * 1.0 + 24 * 5.0) / 64)
    assert planner.free_space(low_clutter.view) == pytest.approx(4.0)
    assert planner.choose("bed", [open_door, low_clutter]).choice == 1


def test_missing_category_channel_table_or_target_are_clear_errors() -> None:
    planner = SemanticPlanner(LABELS)
    with pytest.raises(UnknownTargetError, match="set_category_table"):
        planner.choose("chair", [option(2.0)])
    planner.set_category_table(TABLE)
    with pytest.raises(SemanticsRequiredError, match="synthesizer with semantics"):
        planner.choose("chair", [option(2.0), option(3.0, category=False)])
    with pytest.raises(UnknownTargetError, match="not in the category table"):
        planner.choose("toaster", [option(2.0)])
    with pytest.raises(PlannerInputError, match="no options"):
        planner.choose("chair", [])
    # Names are compared normalised.
    assert planner.choose("TV monitor", [option(2.0), option(3.0)]).choice == 1


def test_random_planner_is_uniform_and_seeded() -> None:
    options = [option(2.0) for _ in range(6)]
    planner = RandomPlanner(seed=3)
    choices = [planner.choose("chair", options).choice for _ in range(600)]
    counts = np.bincount(choices, minlength=6)
    assert counts.min() > 60  # each of six options near 100 times
    again = RandomPlanner(seed=3)
    assert [again.choose("chair", options).choice for _ in range(600)] == choices
    with pytest.raises(PlannerInputError):
        planner.choose("chair", [])


def test_planners_declare_whether_they_read_semantics() -> None:
    """The semantic stand-in reads the category channel; the random planner inherits the Protocol's False."""
    assert SemanticPlanner(LABELS, category_table=TABLE).needs_semantics is True
    assert RandomPlanner().needs_semantics is False and isinstance(RandomPlanner(), Planner)
    # Both planners raise the one PlannerInputError, which is a ValueError.
    assert issubclass(SemanticsRequiredError, PlannerInputError) and issubclass(PlannerInputError, ValueError)


# -- learned semantics: the model on each option's RGB, never the label channel --------------------
class CountingSegmenter:
    """Class 1 (chair) wherever the option's RGB is red; counts its batched calls."""

    class_table = {"chair": 1}

    def __init__(self) -> None:
        self.calls: list[int] = []

    def class_index(self, category: str, who: str = "") -> int:
        if category not in self.class_table:
            raise UnknownTargetError(f"{category}: closed-set")
        return self.class_table[category]

    def segment(self, views):
        self.calls.append(len(views))
        return [np.where(np.asarray(v.rgb)[..., 0] > 200, 1, 0) for v in views]


def red_option(wall_depth: float, red_pixels: int) -> Option:
    base = option(wall_depth, category=False)
    rgb = np.zeros((64, 64, 3), np.uint8)
    rgb.reshape(-1, 3)[:red_pixels, 0] = 255
    return Option(view=base.view.with_(rgb=rgb), pose=base.pose)


def test_learned_semantics_read_the_imagined_rgb_in_one_batch() -> None:
    from imaginenav.planners.semantic import SemanticPlannerConfig

    segmenter = CountingSegmenter()
    planner = SemanticPlanner(SemanticPlannerConfig(semantics="learned"), segmenter=segmenter)
    assert planner.needs_semantics is False and SemanticPlanner.needs_semantics is True
    # No option carries a category channel; the second shows the most red (chair) pixels.
    decision = planner.choose("chair", [red_option(4.0, 10), red_option(1.0, 300), red_option(3.0, 100)])
    assert segmenter.calls == [3]
    assert decision.choice == 1 and decision.raw["rule"] == "target" and decision.raw["semantics"] == "learned"
    assert decision.raw["target_pixels"] == [10, 300, 100]
    # Few red pixels: free space decides, as with labels.
    assert planner.choose("chair", [red_option(2.0, 5), red_option(4.0, 5)]).raw["rule"] == "free_space"
    with pytest.raises(UnknownTargetError, match="closed-set"):
        planner.choose("bed", [red_option(2.0, 5)])


def test_labels_semantics_ignore_the_rgb_and_bad_semantics_are_refused() -> None:
    from imaginenav.planners.semantic import SemanticPlannerConfig

    planner = SemanticPlanner(SemanticPlannerConfig(semantics="labels"), category_table=TABLE)
    assert planner.segmenter is None and "semantics" not in planner.choose("chair", [option(2.0, 50)]).raw
    with pytest.raises(SemanticsRequiredError, match="learned"):
        planner.choose("chair", [red_option(2.0, 300)])
    with pytest.raises(ValueError, match="semantics"):
        SemanticPlanner(SemanticPlannerConfig(semantics="vlm"))


def test_the_registry_builds_a_learned_planner_from_a_checkpoint_that_needs_no_labels(tmp_path) -> None:
    import torch

    from imaginenav.compose.registry import PLANNERS
    from imaginenav.core.build import BuildContext
    from imaginenav.perception.checkpoint import save_segmentation_checkpoint
    from imaginenav.perception.model import SegmentationNet

    torch.manual_seed(0)
    save_segmentation_checkpoint(SegmentationNet(["none", "chair"], input_size=32), tmp_path / "seg")
    options = {"semantics": "learned", "perception_checkpoint": str(tmp_path / "seg")}
    PLANNERS.check_options("semantic", options)
    ctx = BuildContext(camera_spec=None, category_table=TABLE, seed=0)  # type: ignore[arg-type]
    planner = PLANNERS.resolve("semantic")(options, ctx)
    assert planner.needs_semantics is False
    decision = planner.choose("chair", [red_option(2.0, 0), red_option(4.0, 0)])
    assert decision.raw["semantics"] == "learned" and len(decision.raw["target_pixels"]) == 2
