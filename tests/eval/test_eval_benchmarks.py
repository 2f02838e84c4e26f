"""``--benchmark``: refusals before anything is made, the manifest check, and run.json naming the
dataset, split, seed range and sampled episodes."""

from __future__ import annotations

import argparse
import json

import pytest

from imaginenav.core.errors import OptionError
from imaginenav.core.flags import given_flags
from imaginenav.eval import benchmarks
from imaginenav.eval.benchmarks import BENCHMARKS, Benchmark, BenchmarkMismatchError, ensure_benchmark_dataset, get_benchmark
from imaginenav.eval.cli import add_eval_arguments, eval_options_from_args, evaluate
from imaginenav.eval.sampling import episode_keys, sample_episodes
from imaginenav.world.episodes import read_dataset


def _options(*argv):
    """(run options, eval options, the flags given), as the command line makes them."""
    parser = argparse.ArgumentParser()
    add_eval_arguments(parser)
    args = parser.parse_args([*argv, "--no-progress"])
    return (*eval_options_from_args(args), given_flags(args))


def test_the_registry_holds_the_standard_and_full_protocols():
    standard, full = get_benchmark("standard"), get_benchmark("full")
    assert standard.split == full.split == "test" and standard.houses >= 40
    assert (standard.episodes, full.episodes) == (200, 1000)
    assert standard.manifest_settings() == full.manifest_settings()  # one dataset for both
    with pytest.raises(OptionError, match="known: standard, full"):
        get_benchmark("nope")


@pytest.mark.parametrize(
    ("flags", "refused"),
    [
        (["--split", "val"], "--split val"),
        (["--episodes", "20"], "--episodes 20"),
        (["--sample-seed", "3"], "--sample-seed 3"),
        (["--env", "habitat"], "--env habitat"),
    ],
)
def test_a_conflicting_flag_is_refused_before_any_dataset_is_made(tmp_path, flags, refused):
    run, options, given = _options("--benchmark", "standard", "--dataset", str(tmp_path / "bench"), "--methods", "random", *flags)
    with pytest.raises(OptionError, match=f"--benchmark standard fixes .*refused: {refused}"):
        evaluate(run, options, given=given)
    assert not (tmp_path / "bench").exists()


def test_the_benchmarks_own_settings_are_not_conflicts(tmp_path, monkeypatch):
    made = []
    monkeypatch.setattr(benchmarks, "ensure_benchmark_dataset", lambda b, root, progress: made.append(root) or root)
    run, options, given = _options("--benchmark", "standard", "--split", "test", "--episodes", "200", "--dataset", str(tmp_path))
    from imaginenav.eval.cli import _apply_benchmark

    run, benchmark = _apply_benchmark(run, options, given)
    assert benchmark is BENCHMARKS["standard"] and run.split == "test" and made == [str(tmp_path)]


def test_a_dataset_made_otherwise_is_refused_naming_what_differs(tmp_path):
    (tmp_path / "test").mkdir()
    manifest = {"split": "test", "houses": 10, "seed": 0, "episodes_per_category": 4}
    (tmp_path / "test" / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(BenchmarkMismatchError, match="houses is 10, the benchmark's is 50"):
        ensure_benchmark_dataset(BENCHMARKS["standard"], tmp_path, progress=False)
    # The same settings from another house generator: other houses; no version recorded: passes.
    from imaginenav.world.house import GENERATOR_VERSION

    manifest = {"split": "test", "houses": 50, "seed": 0, "episodes_per_category": 4}
    for version, refused in ((GENERATOR_VERSION - 1, True), (GENERATOR_VERSION, False), (None, False)):
        (tmp_path / "test" / "manifest.json").write_text(json.dumps({**manifest, "house_generator_version": version}))
        if refused:
            with pytest.raises(BenchmarkMismatchError, match="house_generator_version"):
                ensure_benchmark_dataset(BENCHMARKS["standard"], tmp_path, progress=False)
        else:
            assert ensure_benchmark_dataset(BENCHMARKS["standard"], tmp_path, progress=False) == tmp_path
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "stray.json").write_text("{}")
    with pytest.raises(BenchmarkMismatchError, match="no readable manifest"):
        ensure_benchmark_dataset(Benchmark("x", split="other"), tmp_path, progress=False)


def test_choose_episodes_and_the_dataset_record_name_the_sample_split_and_seed_range(builtin_dataset):
    from imaginenav.eval.cli import _choose_episodes, dataset_record

    episodes = read_dataset(builtin_dataset, "val").episodes
    run, options, _ = _options("--dataset", str(builtin_dataset), "--episodes", "3", "--sample-seed", "5")
    ids, how = _choose_episodes(run, options, None)
    assert ids == sample_episodes(episode_keys(episodes), 3, seed=5)
    assert how["seed"] == 5 and "round-robin" in how["method"]
    run, options, _ = _options("--dataset", str(builtin_dataset))
    ids, how = _choose_episodes(run, options, None)
    assert ids == [str(e.episode_id) for e in episodes]
    assert how == {"method": "all, in file order", "seed": None}
    record = dataset_record(run)
    assert record["split"] == "val" and record["manifest"]["house_seeds"]["first"] == 100_000


@pytest.mark.slow
def test_run_json_names_the_split_its_seed_range_and_the_sampled_episodes(builtin_dataset, tmp_path):
    out = tmp_path / "eval"
    run, options, given = _options(
        "--dataset", str(builtin_dataset), "--methods", "random", "--episodes", "3", "--sample-seed", "5",
        "--max-steps", "3", "--out", str(out),
    )  # fmt: skip
    evaluate(run, options, given=given)
    record = json.loads((out / "run.json").read_text())["config"]
    expected = sample_episodes(episode_keys(read_dataset(builtin_dataset, "val").episodes), 3, seed=5)
    assert record["episodes"]["ids"] == expected and record["episodes"]["seed"] == 5
    dataset = record["dataset"]
    assert dataset["split"] == "val" and "model selection" in dataset["split_role"]
    assert dataset["manifest"]["house_seeds"]["first"] == 100_000 and dataset["manifest"]["house_seeds"]["last"] == 100_001
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(r["episode_id"] for r in rows) == sorted(expected)
    for r in rows:
        # random may STOP anywhere; within three steps it cannot be stuck (nothing is 30 steps back);
        # a STOP as the budget's last action is the steps running out (eval.episode.outcome_fields)
        stopped_early = r["called_stop"] and r["num_steps"] < 3
        assert r["failure_kind"] == ("stop_away" if stopped_early else "exploring")
        assert r["geodesic_distance"] > 0 and r["target_detected"] is None  # random has no detector
    for name in ("table", "table_by_category", "table_by_geodesic", "table_paired", "table_failures"):
        assert (out / f"{name}.md").is_file() and (out / f"{name}.csv").is_file()
    assert "Failure kinds" in (out / "report.html").read_text()


@pytest.mark.slow
def test_a_missing_benchmark_dataset_is_made_and_then_evaluated(tmp_path, monkeypatch):
    tiny = Benchmark("tiny", houses=1, episodes_per_category=1, episodes=3)
    monkeypatch.setitem(BENCHMARKS, "tiny", tiny)
    out = tmp_path / "eval"
    run, options, given = _options(
        "--benchmark", "tiny", "--dataset", str(tmp_path / "bench"), "--methods", "random", "--max-steps", "2", "--out", str(out)
    )
    evaluate(run, options, given=given)
    manifest = json.loads((tmp_path / "bench" / "test" / "manifest.json").read_text())
    assert manifest["split_role"].startswith("reporting only") and manifest["episodes_per_category"] == 1
    # one episode of every HM3D category the house has (--episodes-per-category)
    from collections import Counter

    from imaginenav.world.categories import GOAL_CATEGORIES_HM3D

    made = read_dataset(tmp_path / "bench", "test")
    pairs = Counter((e.scene_id, e.object_category) for e in made.episodes)
    (scene,) = {e.scene_id for e in made.episodes}
    has = {c for c in GOAL_CATEGORIES_HM3D if c in made.categories_in_scene(scene)}
    assert set(pairs.values()) == {1} and {c for _, c in pairs} == has and len(has) >= 3
    record = json.loads((out / "run.json").read_text())["config"]
    assert record["benchmark"]["name"] == "tiny" and record["dataset"]["split"] == "test"
    assert len(record["episodes"]["ids"]) == 3
    evaluate(run, options, given=given)  # the second time the dataset is there and matches
