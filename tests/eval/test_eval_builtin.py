"""`imaginenav eval` end to end on the built-in world: same seed, same results; tables and report."""

import argparse
import json

import pytest

from imaginenav.eval.cli import add_eval_arguments, dry_run_estimate, eval_options_from_args, evaluate
from imaginenav.eval.results import NONDETERMINISTIC_KEYS, load_results

pytestmark = pytest.mark.gl


def _args(dataset, out, *extra):
    parser = argparse.ArgumentParser()
    add_eval_arguments(parser)
    return eval_options_from_args(
        parser.parse_args(
            [
                "--dataset",
                str(dataset),
                "--methods",
                "uniform-warp,random",
                "--episodes",
                "2",
                "--resolution",
                "64",
                "64",
                "--max-steps",
                "30",
                "--out",
                str(out),
                "--no-progress",
                *extra,
            ]
        )
    )


def _rows(path):
    return sorted(
        ({k: v for k, v in r.items() if k not in NONDETERMINISTIC_KEYS} for r in load_results(path)),
        key=lambda r: (r["method"], r["episode_id"]),
    )


@pytest.mark.slow
def test_two_runs_with_the_same_seed_give_identical_episodes(builtin_dataset, tmp_path):
    first = evaluate(*_args(builtin_dataset, tmp_path / "a"))
    second = evaluate(*_args(builtin_dataset, tmp_path / "b"))
    assert first["episodes"] == second["episodes"] == 4 and first["errors"] == 0
    rows_a, rows_b = _rows(tmp_path / "a" / "results.jsonl"), _rows(tmp_path / "b" / "results.jsonl")
    assert rows_a == rows_b
    assert all(r["num_steps"] <= 30 for r in rows_a)
    for name in ("table.md", "table.csv", "table_by_category.md", "report.html", "run.json"):
        assert (tmp_path / "a" / name).is_file(), name
    assert "uniform-warp" in (tmp_path / "a" / "table.md").read_text()
    record = json.loads((tmp_path / "a" / "run.json").read_text())
    assert "git_revision" in record and record["seeds"] == {"run": 0, "sample": 0}  # --episodes: a sample


def test_running_again_skips_what_is_done(builtin_dataset, tmp_path):
    evaluate(*_args(builtin_dataset, tmp_path))
    before = (tmp_path / "results.jsonl").read_text()
    again = evaluate(*_args(builtin_dataset, tmp_path))
    assert again["episodes"] == 4
    assert (tmp_path / "results.jsonl").read_text() == before  # nothing re-run, nothing appended
    # Every row says how trapped its trajectory was, whatever the method (random included).
    rows = load_results(tmp_path / "results.jsonl")
    for r in rows:
        assert 0.0 <= r["revisit_share"] <= 1.0
        assert r["area_seen_m2"] > 0.0 and r["area_seen_per_100_steps"] == pytest.approx(
            100.0 * r["area_seen_m2"] / r["num_steps"], rel=1e-3
        )
    assert "Revisits (%)" in (tmp_path / "table_exploration.md").read_text()


def test_dry_run_estimates_vlm_cost_without_calling(builtin_dataset, tmp_path):
    result = evaluate(*_args(builtin_dataset, tmp_path, "--vlm-model", "gpt-4o-mini", "--dry-run"))
    assert result["dry_run"] and result["calls"] > 0 and result["estimated_cost_usd"] > 0
    assert result["calls"] == result["planner_calls"] + result["detector_calls"] + result["reask_calls"]
    assert not (tmp_path / "results.jsonl").exists()


def test_dry_run_counts_every_vlm_call():
    """The planner once per cycle, a VLM detector per cycle and per step, and the re-asks."""
    from types import SimpleNamespace

    def job(**method):
        return SimpleNamespace(config={"method": {"agent": "imaginenav", **method}})

    jobs = [job(planner="vlm", detector="semantic"), job(planner="vlm", detector="vlm"), job(planner="semantic")]
    jobs.append(SimpleNamespace(config={"method": {"agent": "fbe", "detector": "vlm"}}))
    est = dry_run_estimate(jobs, {"model": "gpt-4o-mini"}, cycles_per_episode=10, steps_per_episode=100, reask_share=0.1)
    assert est["vlm_episodes"] == 3 and est["planner_calls"] == 20 and est["detector_calls"] == 2 * 110
    assert est["reask_calls"] == 24 and est["calls"] == 264
