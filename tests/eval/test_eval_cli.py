"""``imaginenav eval`` refuses before it writes: a refused resume or a second eval (the results lock)
leaves ``run.json`` as it was, and unknown component options are one error before any job runs."""

from __future__ import annotations

import argparse
import json

import pytest

from imaginenav.core.errors import InputError, UnknownOptionError
from imaginenav.eval.cli import add_eval_arguments, eval_options_from_args, evaluate
from imaginenav.eval.results import ResultsFileLockedError, exclusive_lock
from imaginenav.eval.runner import ResumeMismatchError
from imaginenav.eval.sampling import episode_keys, sample_episodes
from imaginenav.world.episodes import read_dataset

RUN_JSON = b'{"a run that happened": true}\n'
"""An earlier run's record, which a refused run must leave byte for byte."""


def _options(dataset, out, *extra):
    parser = argparse.ArgumentParser()
    add_eval_arguments(parser)
    argv = ["--dataset", str(dataset), "--methods", "random", "--episodes", "1", "--out", str(out), "--no-progress", *extra]
    return eval_options_from_args(parser.parse_args(argv))


def _earlier_run(out, rows):
    out.mkdir(parents=True)
    (out / "run.json").write_bytes(RUN_JSON)
    (out / "results.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
    return (out / "results.jsonl").read_bytes()


def test_a_refused_resume_leaves_run_json_as_it_was(builtin_dataset, tmp_path):
    # --episodes 1 runs the sample's first episode (eval.sampling), not the file's
    first = sample_episodes(episode_keys(read_dataset(builtin_dataset, "val").episodes), 1, seed=0)[0]
    row = {"method": "random", "episode_id": first, "split": "val", "seed": 1, "status": "ok", "config_sha256": "0" * 16}
    results = _earlier_run(tmp_path / "eval", [row])
    with pytest.raises(ResumeMismatchError, match="use a new results file"):
        evaluate(*_options(builtin_dataset, tmp_path / "eval"))
    assert (tmp_path / "eval" / "run.json").read_bytes() == RUN_JSON
    assert (tmp_path / "eval" / "results.jsonl").read_bytes() == results
    assert sorted(p.name for p in (tmp_path / "eval").iterdir()) == ["results.jsonl", "results.jsonl.lock", "run.json"]


def test_results_of_another_dataset_are_not_resumed(builtin_dataset, tmp_path):
    # The same folder made again (another generator, same seeds) is another dataset: its digest differs.
    from imaginenav.core.files import file_sha256
    from imaginenav.eval.cli import dataset_record

    out = tmp_path / "eval"
    record = dataset_record(_options(builtin_dataset, out)[0])
    assert record["episodes_sha256"] == file_sha256(builtin_dataset / "val")
    stale = json.dumps({"config": {"dataset": {**record, "episodes_sha256": "f" * 64}}}).encode()
    results = _earlier_run(out, [])
    (out / "run.json").write_bytes(stale)
    with pytest.raises(ResumeMismatchError, match="another dataset"):
        evaluate(*_options(builtin_dataset, out))
    assert (out / "run.json").read_bytes() == stale
    assert (out / "results.jsonl").read_bytes() == results


def test_a_second_eval_refused_by_the_lock_leaves_run_json_as_it_was(builtin_dataset, tmp_path):
    _earlier_run(tmp_path / "eval", [])
    with exclusive_lock(tmp_path / "eval" / "results.jsonl"):  # the first eval, still running
        with pytest.raises(ResultsFileLockedError, match="being written by another run"):
            evaluate(*_options(builtin_dataset, tmp_path / "eval"))
    assert (tmp_path / "eval" / "run.json").read_bytes() == RUN_JSON
    assert not list((tmp_path / "eval").glob("run.*.json"))  # nor moved aside as an older record


def test_an_unknown_component_option_with_methods_is_one_error_before_any_job(builtin_dataset, tmp_path):
    with pytest.raises(UnknownOptionError) as info:
        evaluate(*_options(builtin_dataset, tmp_path / "eval", "--methods", "random,imaginenav", "--planner-opt", "foo=1"))
    message = str(info.value)
    assert message.startswith("method 'imaginenav': unknown option(s) ['foo'] for planner 'semantic' (--planner-opt)")
    assert "known: ['band', 'min_target_pixels', 'perception_checkpoint', 'semantics']" in message and "\n" not in message
    assert info.value.unknown == ["foo"] and info.value.known == [
        "band",
        "min_target_pixels",
        "perception_checkpoint",
        "semantics",
    ]
    assert not (tmp_path / "eval" / "results.jsonl").exists()  # no job ran, not one error row per episode


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        (("--agent-opt", "nope=1"), "method 'random': unknown option(s) ['nope'] for agent 'random' (--agent-opt)"),
        (("--env-opt", "nope=1"), "method 'random': unknown option(s) ['nope'] for env 'builtin' (--env-opt)"),
    ],
)
def test_unknown_agent_and_env_options_are_refused_before_any_job(builtin_dataset, tmp_path, flags, expected):
    with pytest.raises(InputError) as info:
        evaluate(*_options(builtin_dataset, tmp_path / "eval", *flags))
    assert str(info.value).startswith(expected)
    assert not (tmp_path / "eval").exists()


def test_known_options_pass_the_check_and_dry_run_counts_the_jobs(builtin_dataset, tmp_path):
    result = evaluate(
        *_options(
            builtin_dataset, tmp_path / "eval", "--methods", "random,imaginenav", "--planner-opt", "band=[0.4, 0.6]", "--dry-run"
        )
    )
    assert result["dry_run"] and result["jobs"] == 2
