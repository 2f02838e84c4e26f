"""The human-like demonstrator and its recording: Habitat-Web files that read back, success, and not the shortest path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from imaginenav.core.types import Action
from imaginenav.training import recording
from imaginenav.training.demonstrator import DemonstratorConfig, DemonstratorError, HumanLikeDemonstrator, episode_rng
from imaginenav.training.demos import iter_trajectories, read_demonstrations
from imaginenav.training.recording import SUMMARY_NAME, record_demonstrations, run_demonstration, turn_fraction

pytestmark = pytest.mark.gl

TURNS = (int(Action.TURN_LEFT), int(Action.TURN_RIGHT))


@pytest.fixture(scope="module")
def recorded(builtin_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("demos")
    summary = record_demonstrations(builtin_dataset, "val", out, seed=3, progress=False)
    return out, summary


def test_demonstrations_are_written_in_habitat_web_layout_and_read_back(builtin_dataset, recorded):
    out, summary = recorded
    assert (out / "val" / "val.json.gz").is_file()
    assert len(list((out / "val" / "content").glob("*.json.gz"))) == 2
    assert not (out / "val" / "_progress").exists(), "progress files are removed once the split is written"
    on_disk = json.loads((out / "val" / SUMMARY_NAME).read_text())
    assert on_disk["episodes"] == summary["episodes"] == 8

    dataset = read_demonstrations(out, "val")
    assert len(dataset.episodes) == 8
    assert all(key.startswith("house_") for key in dataset.goals_by_category)
    for episode in dataset.episodes:
        replay = episode.reference_replay
        assert replay[0].action == "STOP" and replay[-1].action == "STOP"
        assert replay[0].position == episode.start_position

    # The recording is deterministic: the same episode and seed give the trajectory that was read back.
    episode = dataset.episodes[5]
    env = recording._make_env(builtin_dataset, "val", [episode.episode_id], 128)
    try:
        run = run_demonstration(
            env, HumanLikeDemonstrator(env), episode.episode_id, episode_rng(3, episode.scene_id, episode.episode_id)
        )
    finally:
        env.close()
    trajectory = next(t for t in iter_trajectories(dataset.episodes) if t.episode_id == episode.episode_id)
    assert trajectory.actions.tolist() == run.actions
    np.testing.assert_allclose(trajectory.positions, np.asarray(run.positions), atol=1e-9)
    np.testing.assert_allclose(trajectory.yaws, np.asarray(run.yaws), atol=1e-9)
    assert np.all(trajectory.pitches == 0.0)


def test_demonstrations_succeed_but_are_not_shortest_paths(recorded):
    out, summary = recorded
    reference = summary["shortest_path"]
    assert summary["success_rate"] >= 0.75
    assert reference["success_rate"] == 1.0
    assert summary["spl"] < reference["spl"] - 0.1
    assert summary["turn_fraction"] > reference["turn_fraction"] + 0.05
    trajectories = list(iter_trajectories(read_demonstrations(out, "val").episodes))
    # People look around first: most demonstrations open with turns in place.
    opening_turns = [all(a in TURNS for a in t.actions[1:3]) for t in trajectories]
    assert np.mean(opening_turns) >= 0.5
    # And they walk: every demonstration moves forward for most of a metre at least.
    assert all(np.count_nonzero(t.actions == Action.MOVE_FORWARD) >= 3 for t in trajectories)


class _LayoutGuard:
    """The env, but its house (layout, goals) is off limits until the demonstrator has seen the target."""

    def __init__(self, env):
        self._env = env
        self.demonstrator = None
        self.layout_reads_before_target = 0

    def __getattr__(self, name):
        if name in ("scene", "dataset") and self.demonstrator is not None and self.demonstrator.phase != "approaching":
            self.layout_reads_before_target += 1
        return getattr(self._env, name)


def test_exploration_uses_only_its_observations(builtin_dataset):
    env = recording._make_env(builtin_dataset, "val", ["0", "1"], 128)
    guard = _LayoutGuard(env)
    try:
        demonstrator = HumanLikeDemonstrator(guard)
        guard.demonstrator = demonstrator
        for episode_id in ("0", "1"):
            scene_id = next(e.scene_id for e in env.episodes if e.episode_id == episode_id)
            run = run_demonstration(guard, demonstrator, episode_id, episode_rng(0, scene_id, episode_id))
            assert run.metrics["saw_target"]
    finally:
        env.close()
    assert guard.layout_reads_before_target == 0


@pytest.mark.slow  # 22 s of recording; run by the slow-test command (CI keeps under 15 minutes)
def test_recording_resumes_from_finished_houses(builtin_dataset, tmp_path, monkeypatch):
    calls = []
    original = recording._record_scene

    def crash_on_second_house(job):
        calls.append(job["scene_id"])
        if len(calls) == 2:
            raise KeyboardInterrupt("interrupted")
        return original(job)

    monkeypatch.setattr(recording, "_record_scene", crash_on_second_house)
    with pytest.raises(KeyboardInterrupt):
        record_demonstrations(builtin_dataset, "val", tmp_path, num_episodes=6, progress=False, reference=False)
    assert len(list((tmp_path / "val" / "_progress").glob("*.json.gz"))) == 1
    calls.clear()
    monkeypatch.setattr(recording, "_record_scene", lambda job: (calls.append(job["scene_id"]), original(job))[1])
    summary = record_demonstrations(builtin_dataset, "val", tmp_path, num_episodes=6, progress=False, reference=False)
    assert len(calls) == 1, "the finished house is not recorded again"
    assert summary["episodes"] == 6 and "shortest_path" not in summary


def test_bad_inputs_say_what_is_wrong(builtin_dataset, tmp_path):
    with pytest.raises(DemonstratorError, match="num_episodes"):
        record_demonstrations(builtin_dataset, "val", tmp_path, num_episodes=0, progress=False)
    with pytest.raises(DemonstratorError, match="temperature"):
        DemonstratorConfig(temperature=-1.0)
    with pytest.raises(DemonstratorError, match="make no map"):
        DemonstratorConfig(grid={"cell_size": 5.0})


def test_config_round_trips_through_a_workers_job():
    """A worker rebuilds the config from ``asdict`` (nested mappings for the mapping configs)."""
    from dataclasses import asdict

    config = DemonstratorConfig(grid={"pixel_stride": 4}, temperature=0.3)
    assert DemonstratorConfig(**asdict(config)) == config
    assert config.grid.collision_weight == 10_000 and config.costs.inflation_cost == 2.0


def test_turn_fraction_counts_turns_among_actions():
    assert turn_fraction([1, 2, 3, 1]) == 0.5
    assert turn_fraction([]) == 0.0
