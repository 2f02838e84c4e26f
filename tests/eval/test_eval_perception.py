"""Choosing the learned detector's thresholds by replaying recorded views."""

from __future__ import annotations

import pytest

from imaginenav.eval.perception import CalibrationError, choose_thresholds, f_beta, parse_limits, replay_thresholds


def episode(*views):
    """Records ``[call, view, truth_pixels, fired, blob at limit 0, blob at limit 1]``."""
    return {"views": [list(v) for v in views]}


ROWS = [
    # A small false blob at call 0, the true target at call 1: only a high min_pixels gets it right.
    episode((0, 0, 0, 0, 30, 30), (1, 0, 200, 0, 300, 100)),
    # The target is seen truly and large, near.
    episode((0, 0, 150, 0, 400, 400)),
    # Never truly seen; a far false blob that the depth limit removes.
    episode((0, 0, 0, 0, 150, 0)),
]


def test_replay_scores_the_first_detection_of_each_episode() -> None:
    grid = {(g["min_pixels"], g["max_distance"]): g for g in replay_thresholds(ROWS, [20, 100], [None, 3.0])}
    low = grid[(20, None)]
    assert (low["fired"], low["true_first"], low["truly_seen"]) == (3, 1, 2)
    assert low["precision"] == pytest.approx(1 / 3) and low["recall"] == pytest.approx(0.5)
    best = grid[(100, 3.0)]
    assert (best["fired"], best["true_first"]) == (2, 2) and best["precision"] == 1.0 and best["recall"] == 1.0
    assert choose_thresholds(list(grid.values())) is best


def test_f_beta_weighs_precision_and_the_choice_follows_it() -> None:
    assert f_beta(0.5, 0.5, 0.5) == pytest.approx(0.5) and f_beta(None, 1.0, 0.5) == 0.0
    assert f_beta(0.8, 0.6, 1.0) == pytest.approx(2 * 0.48 / 1.4)
    assert f_beta(0.8, 0.6, 0.5) == pytest.approx(1.25 * 0.48 / (0.25 * 0.8 + 0.6))
    # Precise-but-missing against balanced: F1 takes the balanced pair, F0.5 the precise one.
    precise = {"min_pixels": 640, "precision": 0.82, "recall": 0.675}
    balanced = {"min_pixels": 240, "precision": 0.756, "recall": 0.775}
    for beta, expected in ((1.0, balanced), (0.5, precise)):
        grid = [
            dict(g, f1=f_beta(g["precision"], g["recall"], 1.0), f_beta=f_beta(g["precision"], g["recall"], beta))
            for g in (precise, balanced)
        ]
        assert choose_thresholds(grid)["min_pixels"] == expected["min_pixels"]


def test_ties_go_to_precision_then_the_larger_min_pixels() -> None:
    a = {"f1": 0.8, "precision": 0.9, "min_pixels": 20}
    b = {"f1": 0.8, "precision": 0.9, "min_pixels": 40}
    c = {"f1": 0.8, "precision": 0.7, "min_pixels": 80}
    assert choose_thresholds([a, b, c]) is b
    with pytest.raises(CalibrationError):
        choose_thresholds([])


def test_limits_parse_and_bad_ones_are_refused() -> None:
    assert parse_limits("none, 2.5,4") == [None, 2.5, 4.0]
    for bad in ("", "near", "-1", "inf"):
        with pytest.raises(CalibrationError):
            parse_limits(bad)


def test_test_split_is_refused(tmp_path) -> None:
    from imaginenav.eval.perception import PerceptionCalibrateOptions, calibrate_detector

    with pytest.raises(CalibrationError, match="never tuned on test"):
        calibrate_detector(PerceptionCalibrateOptions(dataset=str(tmp_path), split="test", work=str(tmp_path / "w")))


@pytest.mark.gl
def test_calibrate_records_episodes_chooses_and_writes_the_checkpoint(builtin_dataset, tmp_path) -> None:
    """End to end on two val episodes at 32² with an untrained model: episodes recorded through the
    runner (resumable), the grid replayed, the choice written into the checkpoint's JSON."""
    import json

    import torch

    from imaginenav.detectors.learned import LearnedDetector
    from imaginenav.eval.perception import PerceptionCalibrateOptions, calibrate_detector
    from imaginenav.perception.checkpoint import save_segmentation_checkpoint
    from imaginenav.perception.model import SegmentationNet
    from imaginenav.perception.segmenter import Segmenter
    from imaginenav.perception.trainer import class_names_of
    from imaginenav.world.categories import CATEGORIES

    torch.manual_seed(0)
    save_segmentation_checkpoint(SegmentationNet(class_names_of(dict(CATEGORIES)), input_size=32), tmp_path / "seg")
    options = PerceptionCalibrateOptions(
        dataset=str(builtin_dataset), episodes=2, checkpoint=str(tmp_path / "seg"), resolution=32, min_pixels="1,20",
        max_distance="none,2.0", work=str(tmp_path / "work"), workers=1, progress=False, out=str(tmp_path / "cal.md"),
    )  # fmt: skip
    result = calibrate_detector(options)
    assert result["episodes"] == 2 and result["written"]
    rows = [json.loads(line) for line in (tmp_path / "work" / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 2 and all(len(r["views"]) > 0 and len(r["views"][0]) == 6 for r in rows)
    recorded = json.loads((tmp_path / "seg.json").read_text())["detector"]
    assert recorded["min_pixels"] == result["chosen"]["min_pixels"] and recorded["resolution"] == [32, 32]
    detector = LearnedDetector(segmenter=Segmenter.from_checkpoint(tmp_path / "seg"))
    assert detector.min_pixels == recorded["min_pixels"] and detector.max_distance == recorded["max_distance"]
    assert "| min_pixels |" in (tmp_path / "cal.md").read_text()
    # Run again: nothing is run twice (the runner resumes), the same choice.
    assert calibrate_detector(options)["chosen"] == result["chosen"]


@pytest.mark.gl
@pytest.mark.slow
def test_calibrate_with_navigate_chooses_min_pixels_by_success_and_writes_it(builtin_dataset, tmp_path) -> None:
    """The navigation stage: the method runs once per candidate on the same episodes (through the
    runner, one results file each) and the written min_pixels is the one with the best success
    rate (ties: SPL, then the larger min_pixels); the report has the navigation table."""
    import json

    import torch

    from imaginenav.eval.perception import PerceptionCalibrateOptions, calibrate_detector
    from imaginenav.perception.checkpoint import save_segmentation_checkpoint
    from imaginenav.perception.model import SegmentationNet
    from imaginenav.perception.trainer import class_names_of
    from imaginenav.world.categories import CATEGORIES

    torch.manual_seed(0)
    save_segmentation_checkpoint(SegmentationNet(class_names_of(dict(CATEGORIES)), input_size=32), tmp_path / "seg")
    options = PerceptionCalibrateOptions(
        dataset=str(builtin_dataset), episodes=2, checkpoint=str(tmp_path / "seg"), resolution=32, min_pixels="1,20",
        max_distance="none", work=str(tmp_path / "work"), workers=1, progress=False, out=str(tmp_path / "cal.md"),
        navigate="no-imagination", navigate_min_pixels="1,100000",
    )  # fmt: skip
    result = calibrate_detector(options)
    navigation = {n["min_pixels"]: n for n in result["navigation"]}
    assert set(navigation) == {1, 100000} and all(n["episodes"] == 2 for n in navigation.values())
    # 100000 pixels never fit a 32² view: never detected, so never a success.
    assert navigation[100000]["never_detected"] == 2 and navigation[100000]["success_rate"] == 0.0
    best = max(navigation.values(), key=lambda n: (n["success_rate"], n["spl"], n["min_pixels"]))
    recorded = json.loads((tmp_path / "seg.json").read_text())["detector"]
    assert recorded["min_pixels"] == best["min_pixels"] == result["chosen"]["min_pixels"]
    assert recorded["objective"] == "success rate of no-imagination"
    for pixels in (1, 100000):
        rows = (tmp_path / "work" / f"navigate_{pixels}" / "results.jsonl").read_text().splitlines()
        assert len(rows) == 2 and all(json.loads(r)["method"] == "no-imagination" for r in rows)
    assert "## Navigation" in (tmp_path / "cal.md").read_text()
    with pytest.raises(CalibrationError, match="drop --no-write"):
        calibrate_detector(PerceptionCalibrateOptions(**{**options.__dict__, "write": False}))
