"""Choosing the learned detector's thresholds by replaying recorded views."""

from __future__ import annotations

import pytest

from imaginenav.perception.calibrate import CalibrationError, choose_thresholds, parse_limits, replay_thresholds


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
    from imaginenav.perception.calibrate import PerceptionCalibrateOptions, calibrate_detector

    with pytest.raises(CalibrationError, match="never tuned on test"):
        calibrate_detector(PerceptionCalibrateOptions(dataset=str(tmp_path), split="test", work=str(tmp_path / "w")))
