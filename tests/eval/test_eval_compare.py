"""The comparing tables: geodesic bins, paired differences with paired bootstrap intervals, failure
kinds, and old results rows (without those keys) that still aggregate."""

from __future__ import annotations

import numpy as np
import pytest

from imaginenav.eval.aggregate import (
    GEODESIC_COLUMNS,
    PAIRED_COLUMNS,
    aggregate,
    aggregate_by_geodesic,
    failure_columns,
    failure_counts,
    geodesic_bin,
    paired_bootstrap_diff,
    paired_differences,
    reference_pairs,
    to_markdown,
)


def test_paired_interval_contains_the_true_difference_and_is_narrower_than_unpaired():
    rng = np.random.default_rng(0)
    difficulty = rng.random(300)  # what both methods share: the episode
    a = (rng.random(300) < 0.2 + 0.6 * difficulty).astype(float)
    b = np.where(rng.random(300) < 0.8, a, 0.0)  # b fails on ~20% of a's successes
    true_diff = float(np.mean(a - b))
    mean, lo, hi = paired_bootstrap_diff(a, b, seed=1)
    assert mean == pytest.approx(true_diff) and lo < true_diff < hi
    assert lo > 0  # the paired interval sees that a beats b
    # Unpaired intervals of each mean overlap: only pairing tells them apart.
    from imaginenav.eval.aggregate import bootstrap_ci

    _, a_lo, _ = bootstrap_ci(a, seed=1)
    _, _, b_hi = bootstrap_ci(b, seed=1)
    assert a_lo < b_hi


def test_covers_a_known_shift_about_95_percent_of_the_time():
    rng = np.random.default_rng(2)
    covered = 0
    for t in range(100):
        base = rng.normal(0.0, 1.0, 80)
        a, b = base + 0.3 + rng.normal(0.0, 0.3, 80), base
        _, lo, hi = paired_bootstrap_diff(a, b, n_boot=500, seed=t)
        covered += lo <= 0.3 <= hi
    assert 85 <= covered <= 100


def test_identical_methods_give_a_zero_width_interval_at_zero():
    a = np.array([1.0, 0.0, 1.0, 1.0, 0.0])
    assert paired_bootstrap_diff(a, a.copy()) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="as many"):
        paired_bootstrap_diff(a, a[:3])


def _row(method, episode, success, spl, **extra):
    return {"method": method, "episode_id": str(episode), "status": "ok", "success": success, "spl": spl, **extra}


def test_paired_differences_use_only_the_episodes_both_ran():
    rows = [_row("a", e, 1.0, 0.5) for e in range(10)] + [_row("b", e, 0.0, 0.0) for e in range(5)]
    rows.append({"method": "b", "episode_id": "7", "status": "error"})
    (pair,) = paired_differences(rows, [("a", "b")])
    assert pair["N"] == 5 and pair["dSR"] == 100.0 and pair["dSPL"] == 50.0
    assert pair["dSR_lo"] == pair["dSR_hi"] == 100.0
    assert reference_pairs(["x", "y", "z"]) == [("y", "x"), ("z", "x")]
    assert reference_pairs(["x", "y", "z"], "y") == [("x", "y"), ("z", "y")]
    text = to_markdown([pair], columns=PAIRED_COLUMNS)
    assert "100.0 [100.0, 100.0]" in text and "ΔSR (pp)" in text


def test_paired_rows_give_the_median_spl_over_the_references_hard_episodes():
    # Reference: 0 fails, 1 succeeds at SPL 0.2 (hard), 2 succeeds at 0.9 (not hard), 3 fails.
    ref = [_row("b", 0, 0.0, 0.0), _row("b", 1, 1.0, 0.2), _row("b", 2, 1.0, 0.9), _row("b", 3, 0.0, 0.0)]
    mine = [_row("a", 0, 1.0, 0.6), _row("a", 1, 1.0, 0.4), _row("a", 2, 1.0, 0.1), _row("a", 3, 0.0, 0.0)]
    (pair,) = paired_differences(ref + mine, [("a", "b")])
    assert pair["HardN"] == 3
    assert pair["HardSPLRef"] == pytest.approx(0.0) and pair["HardSPL"] == pytest.approx(40.0)
    text = to_markdown([pair], columns=PAIRED_COLUMNS)
    assert "Median SPL there (%)" in text and "| 3 | 0.0 | 40.0 |" in text
    (easy,) = paired_differences([_row("b", 0, 1.0, 0.9), _row("a", 0, 1.0, 0.5)], [("a", "b")])
    assert easy["HardN"] == 0 and easy["HardSPL"] is None


def test_geodesic_bins_and_their_table():
    assert [geodesic_bin(d) for d in (0.5, 3.0, 5.99, 6.0, 10.0, 25.0, None, float("inf"))] == [
        "< 3 m",
        "3–6 m",
        "3–6 m",
        "6–10 m",
        ">= 10 m",
        ">= 10 m",
        None,
        None,
    ]
    rows = [_row("a", 0, 1.0, 1.0, geodesic_distance=11.0), _row("a", 1, 0.0, 0.0, geodesic_distance=2.0)]
    rows.append(_row("a", 2, 1.0, 0.5))  # an old row: no geodesic, left out of this table only
    table = aggregate_by_geodesic(rows)
    assert [(r["geodesic_bin"], r["SR"], r["N"]) for r in table] == [("< 3 m", 0.0, 1), (">= 10 m", 100.0, 1)]
    assert "Geodesic" in to_markdown(table, columns=GEODESIC_COLUMNS)


def test_failure_kinds_are_counted_per_method():
    kinds = ["success", "never_detected", "stuck", "stuck", "exploring", "stop_away"]
    rows = [_row("a", i, float(k == "success"), 0.0, failure_kind=k) for i, k in enumerate(kinds)]
    rows.append(_row("a", 99, 0.0, 0.0))  # written before failure kinds were recorded
    (counts,) = failure_counts(rows)
    assert counts["N"] == 7 and counts["success"] == 1 and counts["stuck"] == 2 and counts["unrecorded"] == 1
    assert counts["never_detected"] == counts["exploring"] == counts["stop_away"] == 1
    assert set(failure_columns()) <= set(counts)


def test_old_results_rows_without_the_new_keys_still_aggregate_and_show_dashes():
    old = [
        {"method": "fbe", "episode_id": "0", "status": "ok", "success": 1, "spl": 0.4, "soft_spl": 0.5, "distance_to_goal": 0.1},
        {"method": "fbe", "episode_id": "1", "status": "ok", "success": 0, "spl": 0.0, "soft_spl": 0.1, "distance_to_goal": 4.0},
    ]
    (row,) = aggregate(old)
    assert row["SR"] == 50.0 and row["N"] == 2
    assert aggregate_by_geodesic(old) == []
    (counts,) = failure_counts(old)
    assert counts["unrecorded"] == 2
    assert paired_differences(old, []) == []
    (pair,) = paired_differences(old, [("fbe", "missing")])
    assert pair["N"] == 0 and "—" in to_markdown([pair], columns=PAIRED_COLUMNS)
