"""Bootstrap intervals, aggregate tables, markdown and CSV."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from imaginenav.eval.aggregate import (
    PAPER_COLUMNS,
    aggregate,
    aggregate_by_category,
    bootstrap_ci,
    to_csv,
    to_markdown,
)


def test_bernoulli_half_interval_has_the_normal_width_and_contains_the_mean():
    values = np.array([1.0] * 200 + [0.0] * 200)
    mean, lo, hi = bootstrap_ci(values)
    expected_width = 2 * 1.96 * math.sqrt(0.25 / 400)
    assert mean == 0.5 and lo < 0.5 < hi
    assert abs((hi - lo) - expected_width) < 0.2 * expected_width
    assert abs((mean - lo) - (hi - mean)) < 0.02  # symmetric for p = 0.5


def test_interval_covers_the_true_mean_about_95_percent_of_the_time():
    rng = np.random.default_rng(1)
    covered = 0
    trials = 200
    for t in range(trials):
        sample = rng.random(100) < 0.3
        _, lo, hi = bootstrap_ci(sample, n_boot=1000, seed=t)
        covered += lo <= 0.3 <= hi
    assert 0.88 <= covered / trials <= 0.99


def test_bootstrap_is_seeded_order_free_and_handles_edge_cases():
    values = np.random.default_rng(0).normal(size=50)
    assert bootstrap_ci(values, seed=3) == bootstrap_ci(values[::-1], seed=3)
    assert bootstrap_ci(values, seed=3) != bootstrap_ci(values, seed=4)
    assert bootstrap_ci([2.0]) == (2.0, 2.0, 2.0)
    assert all(math.isnan(v) for v in bootstrap_ci([]))
    with pytest.raises(ValueError, match="not finite"):
        bootstrap_ci([1.0, float("nan")])
    # chunked resampling for a large N gives the same kind of interval
    big = np.random.default_rng(2).random(20000)
    mean, lo, hi = bootstrap_ci(big, n_boot=500)
    assert lo < mean < hi and hi - lo < 0.02


def _results():
    rows = []
    for i in range(10):
        rows.append(
            {
                "method": "a",
                "episode_id": f"e{i}",
                "status": "ok",
                "success": i < 3,
                "spl": 0.5 if i < 3 else 0.0,
                "soft_spl": 0.6,
                "distance_to_goal": 1.0 * i,
                "num_steps": 100 + i,
                "object_category": "chair" if i % 2 else "bed",
            }
        )
        rows.append(
            {
                "method": "b",
                "episode_id": f"e{i}",
                "status": "ok",
                "success": True,
                "spl": 1.0,
                "soft_spl": 1.0,
                "distance_to_goal": 0.0,
                "num_steps": 50,
                "object_category": "chair" if i % 2 else "bed",
            }
        )
    rows.append({"method": "a", "episode_id": "e10", "status": "error", "error": "boom"})
    rows.append(
        {
            "method": "b",
            "episode_id": "e10",
            "status": "ok",
            "success": 1,
            "spl": 1.0,
            "distance_to_goal": float("inf"),
            "num_steps": 50,
            "object_category": "bed",
        }
    )
    return rows


def test_aggregate_by_method_in_percent_with_intervals():
    rows = {r["method"]: r for r in aggregate(_results())}
    a, b = rows["a"], rows["b"]
    assert a["N"] == 10 and a["errors"] == 1
    assert a["SR"] == pytest.approx(30.0) and a["SPL"] == pytest.approx(15.0) and a["SoftSPL"] == pytest.approx(60.0)
    assert a["SR_lo"] < 30.0 < a["SR_hi"]
    assert a["DTG"] == pytest.approx(4.5) and a["Steps"] == pytest.approx(104.5)
    assert b["N"] == 11 and b["SR"] == 100.0 and b["SR_lo"] == b["SR_hi"] == 100.0
    assert b["DTG_n"] == 10  # the infinite distance is left out of the mean ...
    assert b["SoftSPL_n"] == 10  # ... as is a missing value
    assert list(rows) == ["a", "b"]


def test_aggregate_by_category():
    rows = aggregate_by_category(_results())
    cells = {(r["method"], r["object_category"]): r for r in rows}
    assert cells[("a", "bed")]["SR"] == pytest.approx(40.0)  # e0 and e2 of the five even ids
    assert cells[("a", "chair")]["SR"] == pytest.approx(20.0)  # e1 of the five odd ids
    assert cells[("b", "bed")]["N"] == 6
    assert cells[("a", None)]["errors"] == 1 and cells[("a", None)]["SR"] is None


def test_markdown_table_has_the_paper_columns():
    text = to_markdown(aggregate(_results()))
    lines = text.strip().splitlines()
    assert lines[0] == "| Method | SR (%) | SPL (%) | SoftSPL (%) | DTG (m) | Steps | N | VLM fallbacks (%) |"
    assert lines[1].startswith("|---|---:|")
    row_a = lines[2].split(" | ")
    # No VLM decision in these rows: the fallback share is a dash, not 0.
    assert row_a[0] == "| a" and row_a[1].startswith("30.0 [") and row_a[-2] == "10" and row_a[-1] == "— |"
    assert len(lines) == 4
    plain = to_markdown(aggregate(_results()), ["method", "SR"], ci=False)
    assert plain.splitlines()[2] == "| a | 30.0 |"


def test_fallback_share_counts_vlm_decisions_only_and_is_a_dash_without_any():
    rows = [
        {"method": "vlm", "success": 1, "vlm_decisions": 6, "vlm_fallbacks": 6},
        {"method": "vlm", "success": 0, "vlm_decisions": 2, "vlm_fallbacks": 0},
        {"method": "vlm", "status": "error", "vlm_decisions": 9, "vlm_fallbacks": 0},  # errors count for nothing
        {"method": "semantic", "success": 1, "vlm_decisions": 0, "vlm_fallbacks": 0, "planner_fallbacks": 3},
        {"method": "old", "success": 1},  # a row written before decisions were counted
    ]
    table = {row["method"]: row for row in aggregate(rows)}
    assert table["vlm"]["Fallbacks"] == pytest.approx(75.0) and table["vlm"]["vlm_decisions"] == 8
    assert table["semantic"]["Fallbacks"] is None and table["old"]["Fallbacks"] is None
    cells = {line.split(" | ")[0]: line.split(" | ")[-1] for line in to_markdown(list(table.values())).splitlines()[2:]}
    assert cells == {"| vlm": "75.0 |", "| semantic": "— |", "| old": "— |"}


def test_csv_round_trip(tmp_path):
    rows = aggregate(_results())
    path = to_csv(rows, tmp_path / "sub" / "table.csv")
    with open(path, newline="") as f:
        back = list(csv.DictReader(f))
    assert [r["method"] for r in back] == ["a", "b"]
    assert float(back[0]["SR"]) == pytest.approx(30.0)
    assert {"SR_lo", "SR_hi", "N", "errors"} <= set(back[0])
    only = to_csv(rows, tmp_path / "paper.csv", columns=PAPER_COLUMNS)
    assert only.read_text().splitlines()[0] == ",".join(PAPER_COLUMNS)


def test_detection_scores_read_the_audit_fields_and_false_stops() -> None:
    from imaginenav.eval.aggregate import DETECTION_COLUMNS, detection_scores, to_markdown

    rows = [
        {
            "method": "a",
            "detection_fired": True,
            "first_detection_true": True,
            "target_truly_seen": True,
            "failure_kind": "success",
        },
        {
            "method": "a",
            "detection_fired": True,
            "first_detection_true": False,
            "target_truly_seen": True,
            "failure_kind": "stop_away",
        },
        {
            "method": "a",
            "detection_fired": False,
            "first_detection_true": None,
            "target_truly_seen": True,
            "failure_kind": "exploring",
        },
        {
            "method": "a",
            "detection_fired": True,
            "first_detection_true": True,
            "target_truly_seen": True,
            "failure_kind": "success",
        },
        {"method": "old", "failure_kind": "stop_away"},  # written before the audit
    ]
    a, old = detection_scores(rows, n_boot=200)
    assert a["DetP"] == pytest.approx(200 / 3) and a["DetR"] == pytest.approx(50.0)
    assert (a["Fired"], a["TrulySeen"], a["N"]) == (3, 4, 4) and a["FalseStops"] == pytest.approx(25.0)
    assert a["DetP_lo"] <= a["DetP"] <= a["DetP_hi"]
    assert old["DetP"] is None and old["Fired"] is None and old["FalseStops"] == pytest.approx(100.0)
    assert "—" in to_markdown([old], columns=DETECTION_COLUMNS)
