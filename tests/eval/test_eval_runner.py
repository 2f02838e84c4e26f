"""Resumable, parallel runs: kills, torn lines, retries, seeds, worker counts, Ray."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import dummy_episode
import pytest
from dummy_episode import make_jobs

from imaginenav.eval.aggregate import aggregate
from imaginenav.eval.executors import EpisodeFnError
from imaginenav.eval.jobs import EpisodeJob, derive_episode_seed
from imaginenav.eval.results import (
    NONDETERMINISTIC_KEYS,
    ResultsFileError,
    ResultsFileLockedError,
    exclusive_lock,
    load_results,
    read_results,
)
from imaginenav.eval.runner import DuplicateJobError, ResumeMismatchError, run_jobs

HERE = Path(__file__).resolve().parent
FN = "dummy_episode:deterministic_episode"


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in NONDETERMINISTIC_KEYS} for r in rows]


def _file_keys(path):
    return [(r["method"], r["episode_id"]) for r in read_results(path)]


def test_episode_seed_is_stable_across_processes_and_distinct():
    here = [derive_episode_seed(3, m, f"ep-{i}") for m in ("a", "b") for i in range(50)]
    code = (
        "from imaginenav.eval.jobs import derive_episode_seed as d;"
        "print([d(3, m, f'ep-{i}') for m in ('a', 'b') for i in range(50)])"
    )
    env = dict(os.environ, PYTHONHASHSEED="123")  # hash() would change with this; sha256 must not
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert json.loads(other.stdout) == here
    assert len(set(here)) == len(here)
    assert all(0 <= s < 2**32 for s in here)
    assert derive_episode_seed(4, "a", "ep-0") != derive_episode_seed(3, "a", "ep-0")


def test_same_seed_same_results_and_numpy_values_stored_as_json(tmp_path):
    jobs = make_jobs(6)
    a = run_jobs(jobs, FN, tmp_path / "a.jsonl", progress=False)
    b = run_jobs(make_jobs(6), dummy_episode.deterministic_episode, tmp_path / "b.jsonl", progress=False)
    assert _strip(a) == _strip(b)
    assert _strip(load_results(tmp_path / "a.jsonl")) == _strip(a)
    assert all(type(r["num_steps"]) is int and r["status"] == "ok" for r in a)
    c = run_jobs(make_jobs(6, run_seed=8), FN, tmp_path / "c.jsonl", progress=False)
    assert _strip(c) != _strip(a)


def test_results_do_not_depend_on_worker_count(tmp_path):
    jobs = make_jobs(5)
    one = run_jobs(jobs, FN, tmp_path / "one.jsonl", workers=1, progress=False)
    two = run_jobs(jobs, FN, tmp_path / "two.jsonl", workers=2, progress=False)
    assert _strip(one) == _strip(two)
    assert sorted(_file_keys(tmp_path / "two.jsonl")) == sorted(j.key for j in jobs)


def test_pool_workers_run_one_thread_each_and_parent_env_is_restored(tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    rows = run_jobs(make_jobs(2), "dummy_episode:thread_env_episode", tmp_path / "r.jsonl", workers=2, progress=False)
    assert all(set(r["env"].values()) == {"1"} for r in rows)
    assert os.getpid() not in {r["pid"] for r in rows}
    assert os.environ["OMP_NUM_THREADS"] == "7" and "LP_NUM_THREADS" not in os.environ


def _run_and_kill(results: Path, n: int, workers: int, kill_after_lines: int, kill_group: bool):
    env = dict(os.environ, DUMMY_EPISODE_DELAY_S="0.25")
    proc = subprocess.Popen(
        [sys.executable, str(HERE / "dummy_episode.py"), str(results), str(n), str(workers)],
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if results.exists() and results.read_bytes().count(b"\n") >= kill_after_lines:
                break
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.02)
        else:
            pytest.fail("the run never wrote its first results")
        if kill_group:
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            os.kill(proc.pid, signal.SIGKILL)  # the parent only: its spawn workers must exit by themselves
        proc.wait(timeout=10)
        if not kill_group:
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                try:
                    os.killpg(proc.pid, 0)
                except ProcessLookupError:
                    break
                time.sleep(0.1)
            else:
                pytest.fail("orphaned pool workers did not exit after their parent was killed")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.mark.parametrize("workers", [1, 2])
def test_sigkill_part_way_then_resume_gives_every_episode_once(tmp_path, workers):
    n = 6  # 12 jobs
    results = tmp_path / "results.jsonl"
    _run_and_kill(results, n, workers, kill_after_lines=3, kill_group=workers == 1)
    written = _file_keys(results)
    assert 3 <= len(written) < 2 * n, "the kill should land part-way"
    assert len(set(written)) == len(written)

    resumed = run_jobs(make_jobs(n), FN, results, workers=workers, progress=False)
    keys = _file_keys(results)
    assert sorted(keys) == sorted(j.key for j in make_jobs(n)), "every episode exactly once"
    assert keys[: len(written)] == written, "nothing done before the kill was run again"

    reference = run_jobs(make_jobs(n), FN, tmp_path / "reference.jsonl", progress=False)
    assert _strip(resumed) == _strip(reference)
    by_method = {r["method"]: r for r in aggregate(load_results(results))}
    assert by_method == {r["method"]: r for r in aggregate(reference)}


def test_torn_last_line_is_dropped_and_file_rewritten(tmp_path, caplog):
    jobs = make_jobs(3)
    results = tmp_path / "r.jsonl"
    full = run_jobs(jobs, FN, tmp_path / "full.jsonl", progress=False)
    lines = (tmp_path / "full.jsonl").read_text().splitlines()
    results.write_text(lines[0] + "\n" + lines[1] + "\n" + lines[2][: len(lines[2]) // 2])
    with caplog.at_level("WARNING"):
        rows = run_jobs(jobs, FN, results, progress=False)
    assert "torn last line" in caplog.text
    keys = _file_keys(results)
    assert sorted(keys) == sorted(j.key for j in jobs)
    assert keys[:2] == [(json.loads(line)["method"], json.loads(line)["episode_id"]) for line in lines[:2]]
    assert all(json.loads(line) for line in results.read_text().splitlines())
    assert _strip(rows) == _strip(full)


def test_damaged_middle_line_is_a_clear_error_and_file_untouched(tmp_path):
    results = tmp_path / "r.jsonl"
    run_jobs(make_jobs(2), FN, results, progress=False)
    lines = results.read_text().splitlines()
    damaged = lines[0] + "\n{not json\n" + "\n".join(lines[1:]) + "\n"
    results.write_text(damaged)
    with pytest.raises(ResultsFileError, match=r"r\.jsonl:2"):
        run_jobs(make_jobs(2), FN, results, progress=False)
    assert results.read_text() == damaged


def test_failed_episode_recorded_as_error_and_retried_next_run(tmp_path):
    marker = tmp_path / "fail-now"
    marker.touch()
    jobs = make_jobs(3)
    for job in jobs:
        job.config.update(fail_marker=str(marker), fail_ids=["ep-1"])
    results = tmp_path / "r.jsonl"
    first = run_jobs(jobs, "dummy_episode:flaky_episode", results, workers=2, progress=False)
    errors = [r for r in first if r["status"] == "error"]
    assert {r["episode_id"] for r in errors} == {"ep-1"} and len(errors) == 2
    assert "simulated failure in ep-1" in errors[0]["error"] and "Traceback" in errors[0]["traceback"]
    assert aggregate(first)[0]["errors"] == 1 and aggregate(first)[0]["N"] == 2

    marker.unlink()
    second = run_jobs(jobs, "dummy_episode:flaky_episode", results, progress=False)
    assert all(r["status"] == "ok" for r in second)
    assert len(read_results(results)) == 6 + 2  # the error rows stay in the log ...
    assert len(load_results(results)) == 6  # ... but each episode is counted once


def test_non_dict_result_is_an_error_row(tmp_path):
    rows = run_jobs(make_jobs(1, methods=("m",)), "dummy_episode:not_a_dict_episode", tmp_path / "r.jsonl", progress=False)
    assert rows[0]["status"] == "error" and "expected a dict" in rows[0]["error"]
    rows = run_jobs(make_jobs(1, methods=("m",)), "dummy_episode:reserved_key_episode", tmp_path / "r2.jsonl", progress=False)
    assert rows[0]["status"] == "error" and "'status'='timeout'" in rows[0]["error"]


def test_changed_seed_or_config_on_resume_is_refused(tmp_path):
    results = tmp_path / "r.jsonl"
    run_jobs(make_jobs(2), FN, results, progress=False)
    with pytest.raises(ResumeMismatchError, match="seed"):
        run_jobs(make_jobs(2, run_seed=99), FN, results, progress=False)
    changed = make_jobs(2)
    changed[0].config["p_success"] = 0.99
    with pytest.raises(ResumeMismatchError, match="config"):
        run_jobs(changed, FN, results, progress=False)


def test_bad_inputs_give_clear_errors(tmp_path):
    job = EpisodeJob("m", "ep-0", "val", 1, {})
    with pytest.raises(DuplicateJobError, match="ep-0"):
        run_jobs([job, EpisodeJob("m", "ep-0", "val", 2, {})], FN, tmp_path / "r.jsonl")
    with pytest.raises(EpisodeFnError, match="no_such_module"):
        run_jobs([job], "no_such_module:f", tmp_path / "r.jsonl")
    with pytest.raises(EpisodeFnError, match="no attribute"):
        run_jobs([job], "dummy_episode:nope", tmp_path / "r.jsonl")
    with pytest.raises(EpisodeFnError, match="top-level function"):
        run_jobs([job], lambda j: {}, tmp_path / "r.jsonl", workers=2)
    with pytest.raises(TypeError, match="seed must be an int"):
        run_jobs([EpisodeJob("m", "e", "val", "1", {})], FN, tmp_path / "r.jsonl")
    assert not (tmp_path / "r.jsonl").exists() or read_results(tmp_path / "r.jsonl") == []


def test_second_writer_on_the_same_file_is_refused(tmp_path):
    results = tmp_path / "r.jsonl"
    with exclusive_lock(results):
        with pytest.raises(ResultsFileLockedError):
            run_jobs(make_jobs(1), FN, results, progress=False)


def test_progress_bar_runs(tmp_path, capsys):
    run_jobs(make_jobs(2), FN, tmp_path / "r.jsonl", progress=True)
    err = capsys.readouterr().err
    assert "SR" in err and "SPL" in err and "4/4" in err


@pytest.mark.slow  # 10 s of Ray start-up; run by the slow-test command (CI keeps under 15 minutes)
def test_ray_local_gives_the_process_pool_results(tmp_path):
    # about 8 s here (starting Ray); under the 15 s that would make it a slow test
    pytest.importorskip("ray", reason="Ray path needs ray: pip install 'imaginenav[ray]'")
    jobs = make_jobs(4)
    pool = run_jobs(jobs, FN, tmp_path / "pool.jsonl", workers=2, progress=False)
    ray_rows = run_jobs(jobs, FN, tmp_path / "ray.jsonl", workers=2, ray_address="local", progress=False)
    assert _strip(ray_rows) == _strip(pool)
    assert sorted(_file_keys(tmp_path / "ray.jsonl")) == sorted(j.key for j in jobs)


def test_on_start_runs_once_after_the_lock_and_the_resume_check_only(tmp_path):
    results = tmp_path / "r.jsonl"
    started: list[int] = []

    def on_start() -> None:
        started.append(len(read_results(results)))  # the rows there when it is called

    rows = run_jobs(make_jobs(2), FN, results, progress=False, on_start=on_start)
    assert started == [0]  # once, before any job ran
    run_jobs(make_jobs(2), FN, results, progress=False, on_start=on_start)
    assert started == [0, len(rows)]  # a resume with nothing left to run starts too
    with pytest.raises(ResumeMismatchError):
        run_jobs(make_jobs(2, run_seed=99), FN, results, progress=False, on_start=on_start)
    with exclusive_lock(results):
        with pytest.raises(ResultsFileLockedError):
            run_jobs(make_jobs(2), FN, results, progress=False, on_start=on_start)
    assert started == [0, len(rows)]  # neither refused run started
