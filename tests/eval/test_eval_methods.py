"""Methods and job configs are typed, and their JSON form is the one earlier runs fingerprinted:
a run resumes on results files written before (same ``config_sha256``)."""

from __future__ import annotations

import argparse

import pytest

from imaginenav.compose.config import ComponentSpec
from imaginenav.compose.options import UnusedFlagError
from imaginenav.core.errors import InputError
from imaginenav.core.flags import given_flags
from imaginenav.eval.cli import _methods, _vlm_options, add_eval_arguments, eval_options_from_args
from imaginenav.eval.jobs import EpisodeJob, config_fingerprint
from imaginenav.eval.methods import (
    BASE_METHODS,
    JobConfig,
    MethodConfig,
    UnknownMethodError,
    legacy_oracle_job_config,
    override_options,
    resolve_methods,
)

_IMAGINENAV = {"agent": "imaginenav", "planner": "semantic", "detector": "semantic", "controller": "geometric"}
OLD_METHODS = {
    "random": {"agent": "random"},
    "fbe": {"agent": "fbe", "detector": "semantic"},
    "no-imagination": {**_IMAGINENAV, "proposer": "none", "synthesizer": "warp"},
    "uniform-oracle": {**_IMAGINENAV, "proposer": "uniform", "synthesizer": "oracle"},
    "imaginenav-oracle": {**_IMAGINENAV, "proposer": "where2imagine", "synthesizer": "oracle"},
    "uniform-warp": {**_IMAGINENAV, "proposer": "uniform", "synthesizer": "warp"},
    "imaginenav": {**_IMAGINENAV, "proposer": "where2imagine", "synthesizer": "warp"},
}
"""The methods as plain dicts, as eval/methods.py wrote them before they were typed (and before the
perception was named: these are the ``-oracle-perception`` rows of today, see
:func:`legacy_oracle_job_config`)."""

README_FINGERPRINTS = {
    "random": "878d934def4df9ec",
    "fbe": "0210c18fa4eae51b",
    "imaginenav": "74842cc81d0a43ad",
    "imaginenav-oracle": "52a651025f2baca0",
    "no-imagination": "616f7e8778ba9547",
    "uniform-oracle": "0f5e6e5ed1d90517",
    "uniform-warp": "d8d6cccd61e3aab7",
}
"""``config_sha256`` of the README's eval command's jobs (``--table all --resolution 128 128
--run-folders --out outputs/eval_builtin``), as results files written before hold them."""


def _options(*argv: str):
    parser = argparse.ArgumentParser()
    add_eval_arguments(parser)
    return eval_options_from_args(parser.parse_args(list(argv)))


def _job_configs(*argv: str, track_given: bool = False) -> dict[str, dict]:
    """The job configs of ``imaginenav eval ARGV``; ``track_given``: pass on which flags were given,
    as the command line does (else only flags that differ from their defaults count)."""
    parser = argparse.ArgumentParser()
    add_eval_arguments(parser)
    namespace = parser.parse_args(list(argv))
    run, options = eval_options_from_args(namespace)
    from pathlib import Path

    out = Path(options.out)
    given = given_flags(namespace) if track_given else None
    methods = _methods(run, options, _vlm_options(run, options, out, max(1, options.workers)), given)
    return {
        name: JobConfig(
            method=m,
            dataset_root=run.dataset,
            env=run.env,
            env_options=run.env_options,
            resolution=run.resolution,
            panorama=run.panorama,
            max_steps=run.max_steps,
            run_folders=str(out / "episodes") if options.run_folders else None,
        ).to_dict()
        for name, m in methods.items()
    }


NEW_METHODS = {
    "fbe-forward": {"agent": "fbe", "detector": "semantic", "agent_options": {"sensing": "forward"}},
    "uniform-warp-no-pullback": {**OLD_METHODS["uniform-warp"], "proposer_options": {"pull_back": False}},
    "imaginenav-no-pullback": {**OLD_METHODS["imaginenav"], "proposer_options": {"pull_back": False}},
}
"""Methods added since (FBE under the common sensing contract; the two pull-back ablations)."""


def _legacy_method(method: MethodConfig) -> dict:
    return legacy_oracle_job_config({"method": method.to_dict()})["method"]


def test_named_methods_have_their_old_json_form():
    oracle = resolve_methods([f"{name}-oracle-perception" for name in BASE_METHODS])
    assert {name: _legacy_method(oracle[f"{name}-oracle-perception"]) for name in BASE_METHODS} == {**OLD_METHODS, **NEW_METHODS}
    assert all(MethodConfig.from_dict(d).to_dict() == d for d in OLD_METHODS.values())
    # The plain names are the learned perception's now.
    assert all(m.detector in (None, "learned") for m in resolve_methods(list(BASE_METHODS)).values())


def test_readme_eval_jobs_keep_their_fingerprints():
    suffixed = _job_configs(
        "--dataset",
        "data/builtin",
        "--methods",
        ",".join(f"{name}-oracle-perception" for name in README_FINGERPRINTS),
        "--episodes",
        "20",
        "--resolution",
        "128",
        "128",
        "--workers",
        "2",
        "--run-folders",
        "--out",
        "outputs/eval_builtin",
    )
    common = {
        "dataset_root": "data/builtin",
        "env": "builtin",
        "env_options": {},
        "resolution": [128, 128],
        "panorama": "rig",
        "max_steps": None,
        "run_folders": "outputs/eval_builtin/episodes",
    }
    # Rows written before the perception was named are these methods' -oracle-perception rows.
    configs = {name.removesuffix("-oracle-perception"): legacy_oracle_job_config(c) for name, c in suffixed.items()}
    assert configs == {name: {**common, "method": OLD_METHODS[name]} for name in README_FINGERPRINTS}
    assert {name: config_fingerprint(c) for name, c in configs.items()} == README_FINGERPRINTS
    assert all(JobConfig.from_dict(c).to_dict() == c for c in configs.values())


def test_custom_method_from_component_flags_names_every_component_and_its_options():
    ((name, config),) = _job_configs(
        "--proposer", "uniform", "--synthesizer", "oracle", "--planner-opt", "min_target_pixels=5"
    ).items()
    assert name == "uniform-oracle-semantic-geometric"
    assert config["method"] == {
        "agent": "imaginenav",
        "proposer": "uniform",
        "proposer_options": {},
        "synthesizer": "oracle",
        "synthesizer_options": {},
        "planner": "semantic",
        "planner_options": {"min_target_pixels": 5},
        "detector": "learned",
        "detector_options": {},
        "controller": "geometric",
        "controller_options": {},
    }
    assert "run_folders" not in config and config["resolution"] is None


def test_vlm_variants_get_the_client_options_with_shared_caps():
    methods = resolve_methods(["imaginenav-vlm"], vlm={"model": "m", "max_calls": 5})
    assert methods["imaginenav-vlm"].planner == "vlm" and methods["imaginenav-vlm"].planner_options == {
        "model": "m",
        "max_calls": 5,
    }
    with pytest.raises(KeyError, match="only ImagineNav variants"):
        resolve_methods(["fbe-vlm"], vlm={"model": "m"})
    with pytest.raises(ValueError, match="needs a VLM endpoint"):
        resolve_methods(["imaginenav-vlm"])
    configs = _job_configs("--methods", "imaginenav", "--vlm-model", "m", "--max-vlm-calls", "9", "--workers", "2", "--out", "o")
    assert configs["imaginenav-vlm"]["method"]["planner_options"] == {"cache_dir": "o/vlm_cache", "model": "m", "max_calls": 4}


def test_job_config_gives_the_run_config_of_its_agent():
    job = EpisodeJob(
        "fbe",
        "3",
        "val",
        11,
        JobConfig(method=BASE_METHODS["fbe"], dataset_root="d", resolution=(64, 64), max_steps=30).to_dict(),
    )
    config = JobConfig.from_dict(job.config).run_config(split=job.split, seed=job.seed)
    assert config.agent_name == "fbe" and config.seed == 11 and config.split == "val" and config.dataset_root == "d"
    assert config.detector == ComponentSpec("learned") and config.proposer is None and config.controller is None
    assert (config.sim.sensor.width, config.sim.sensor.height, config.sim.max_steps) == (64, 64, 30)
    assert config.agent.record_images is False
    imaginenav = JobConfig(method=BASE_METHODS["uniform-oracle"], dataset_root="d", run_folders="x").run_config(
        split="val", seed=0
    )
    assert imaginenav.agent_name == "imaginenav" and imaginenav.agent.record_images is True
    assert imaginenav.synthesizer == ComponentSpec("oracle") and imaginenav.planner == ComponentSpec("semantic")


def test_unknown_keys_are_refused():
    with pytest.raises(ValueError, match="unknown key"):
        MethodConfig.from_dict({"agent": "fbe", "detecter": "semantic"})
    with pytest.raises(ValueError, match="unknown key"):
        JobConfig.from_dict({"method": {"agent": "random"}, "dataset_root": "d", "resolutoin": [1, 1]})


def test_component_options_override_every_method_that_has_the_kind_and_change_its_fingerprint():
    plain = _job_configs("--table", "all")
    tuned = _job_configs("--table", "all", "--planner-opt", "min_target_pixels=5", "--agent-opt", "map_size=200")
    assert set(tuned) == set(plain) == set(OLD_METHODS)
    for name, config in tuned.items():
        method = config["method"]
        if OLD_METHODS[name]["agent"] == "imaginenav":
            assert method["planner_options"] == {"semantics": "learned", "min_target_pixels": 5}, name
            assert "agent_options" not in method, name
        else:  # random and fbe have no planner; their agent takes --agent-opt
            assert "planner_options" not in method and method["agent_options"] == {"map_size": 200}, name
        assert config_fingerprint(config) != config_fingerprint(plain[name]), name  # a resume would be refused
    # Options merge into a method's own (the vlm variant's client options stay; the given keys win).
    vlm = _job_configs("--methods", "imaginenav", "--vlm-model", "m", "--planner-opt", "model=other", "--planner-opt", "x=1")
    assert vlm["imaginenav-vlm"]["method"]["planner_options"] == {"cache_dir": "outputs/eval/vlm_cache", "model": "other", "x": 1}


def test_agent_opt_switches_reach_the_imaginenav_methods_loop():
    jobs = _job_configs("--methods", "imaginenav,uniform-warp-no-pullback", "--agent-opt", "revisit_radius=0")
    for name, config in jobs.items():
        assert config["method"]["agent_options"] == {"revisit_radius": 0}, name
        run = JobConfig.from_dict(config).run_config(split="val", seed=0)
        assert run.agent.revisit_radius == 0 and run.agent_options == {}, name
    assert jobs["uniform-warp-no-pullback"]["method"]["proposer_options"] == {"pull_back": False}


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--methods", "imaginenav", "--planner", "random"], "--planner"),
        (["--methods", "imaginenav", "--proposer", "uniform", "--controller", "ver"], "--proposer, --controller"),
        (["--table", "1", "--agent", "fbe"], "--agent"),
        (["--methods", "random,fbe", "--planner-opt", "seed=1"], "--planner-opt"),
        (["--methods", "uniform-warp", "--agent-opt", "map_size=1"], "--agent-opt"),
    ],
)
def test_component_flags_a_method_would_not_use_are_refused_naming_the_flag(argv, flag):
    with pytest.raises(UnusedFlagError) as info:
        _job_configs(*argv)
    message = str(info.value)
    assert isinstance(info.value, InputError) and "\n" not in message and message.startswith(flag)


def test_a_component_flag_given_with_its_default_value_is_still_refused_with_methods():
    # --planner semantic is the default: only the command line's record of what was given tells it apart.
    assert _job_configs("--methods", "imaginenav", "--planner", "semantic")  # the values alone cannot
    with pytest.raises(UnusedFlagError, match="^--planner: --methods names"):
        _job_configs("--methods", "imaginenav", "--planner", "semantic", track_given=True)
    with pytest.raises(UnusedFlagError, match="^--planner: agent 'fbe' has no planner"):
        _job_configs("--agent", "fbe", "--planner", "semantic", track_given=True)


def test_override_options_leaves_the_methods_given_untouched():
    methods = resolve_methods(["uniform-warp"])
    before = methods["uniform-warp"].to_dict()
    out = override_options(methods, {"proposer": {"margin": 0.5}})
    assert methods["uniform-warp"].to_dict() == before
    assert out["uniform-warp"].proposer_options == {"margin": 0.5}


def test_the_run_record_hashes_the_checkpoint_given_and_refuses_a_damaged_one(tmp_path):
    import shutil

    from imaginenav.eval.cli import _checkpoints
    from imaginenav.proposers.where2imagine import default_checkpoint_path
    from imaginenav.where2imagine.checkpoint import CheckpointError

    shipped = default_checkpoint_path()
    copy = tmp_path / "mine.safetensors"
    shutil.copyfile(shipped, copy)  # no .json beside it: the config embedded in the weights is read
    oracle = "imaginenav-oracle-perception"
    assert _checkpoints(resolve_methods([oracle, "random"])) == {"where2imagine": str(shipped)}
    mine = override_options(
        resolve_methods([oracle, "imaginenav-oracle-oracle-perception"]), {"proposer": {"checkpoint": str(copy)}}
    )
    assert _checkpoints(mine) == {"where2imagine": str(copy)}
    mixed = {**resolve_methods([oracle]), "mine": mine[oracle]}
    assert _checkpoints(mixed) == {f"where2imagine:{oracle}": str(shipped), "where2imagine:mine": str(copy)}
    # Learned perception: the segmentation model and its JSON (the calibrated thresholds) too.
    from imaginenav.perception.checkpoint import default_checkpoint_path as segmentation_path

    assert _checkpoints(resolve_methods(["imaginenav", "fbe"])) == {
        "where2imagine": str(shipped),
        "perception": str(segmentation_path()),
        "perception_config": str(segmentation_path().with_suffix(".json")),
    }
    copy.write_bytes(copy.read_bytes()[:100])  # a torn header
    with pytest.raises(CheckpointError, match="cannot read Where2Imagine checkpoint"):
        _checkpoints(mine)


def test_perception_suffixes_pin_learned_or_oracle_perception():
    from imaginenav.core.perception import DEFAULT_PERCEPTION

    assert DEFAULT_PERCEPTION == "learned"  # the oracle is a named row, never the default
    methods = resolve_methods(
        [
            "imaginenav",
            "imaginenav-learned-perception",
            "imaginenav-oracle-perception",
            "fbe-learned-perception",
            "uniform-oracle-learned-perception",
        ]
    )
    assert methods["imaginenav"].to_dict() == methods["imaginenav-learned-perception"].to_dict()
    assert methods["imaginenav"].detector == BASE_METHODS["imaginenav"].detector == "learned"
    learned = methods["imaginenav-learned-perception"]
    assert learned.detector == "learned" and learned.planner_options == {"semantics": "learned"}
    assert learned.synthesizer_options == {"carry_labels": False}
    oracle = methods["imaginenav-oracle-perception"]
    assert oracle.detector == "semantic" and oracle.planner_options == {"semantics": "labels"}
    assert oracle.synthesizer_options is None
    assert methods["fbe-learned-perception"].to_dict() == {"agent": "fbe", "detector": "learned"}
    # The oracle synthesizer keeps its labels; only its planner and detector change.
    assert methods["uniform-oracle-learned-perception"].synthesizer_options is None
    assert methods["uniform-oracle-learned-perception"].detector == "learned"


def test_perception_suffix_goes_after_vlm_and_unknown_stems_are_refused():
    methods = resolve_methods(["imaginenav-vlm-learned-perception"], vlm={"base_url": "http://x/v1", "model": "m"})
    method = methods["imaginenav-vlm-learned-perception"]
    assert method.planner == "vlm" and method.detector == "learned" and "semantics" not in (method.planner_options or {})
    with pytest.raises(UnknownMethodError, match="perception"):
        resolve_methods(["nothing-learned-perception"])


def test_memory_is_one_switch_a_method_suffix_or_the_memory_flag():
    """The ablation is one command: -memory-<kind> suffixes, or --memory for every ImagineNav method
    (keyframes with the check before stopping); an --agent-opt of the same key wins."""
    jobs = _job_configs("--methods", "imaginenav-memory-none,imaginenav,imaginenav-memory-keyframes,fbe")
    assert jobs["imaginenav-memory-none"]["method"]["agent_options"] == {"memory": "none"}
    assert "agent_options" not in jobs["imaginenav"]["method"]  # today's default, the README's fingerprint
    keyframes = JobConfig.from_dict(jobs["imaginenav-memory-keyframes"]).run_config(split="val", seed=0)
    assert keyframes.agent.memory == "keyframes" and keyframes.agent.confirm_stop is True
    with pytest.raises(UnknownMethodError, match="only ImagineNav variants have a memory"):
        resolve_methods(["fbe-memory-keyframes"])

    jobs = _job_configs("--methods", "uniform-warp,no-imagination", "--memory", "keyframes", "--agent-opt", "confirm_stop=false")
    for name in ("uniform-warp", "no-imagination"):
        assert jobs[name]["method"]["agent_options"] == {"memory": "keyframes", "confirm_stop": False}
    jobs = _job_configs("--methods", "uniform-warp,fbe", "--memory", "none")
    assert jobs["uniform-warp"]["method"]["agent_options"] == {"memory": "none"} and "agent_options" not in jobs["fbe"]["method"]
    for argv, message in (
        (["--methods", "random,fbe", "--memory", "none"], "none of the methods"),
        (["--methods", "imaginenav-memory-none", "--memory", "revisit"], "name their memory already"),
    ):
        with pytest.raises(UnusedFlagError, match=message):
            _job_configs(*argv)


# The fingerprints of the standard protocol's rows in docs/eval/standard, written when plain names
# meant the oracle's perception: --adopt-oracle-rows must find them again under -oracle-perception.
STANDARD_ORACLE_ROWS = {
    "fbe": "19380737658854c5",
    "no-imagination": "0523dd7d1e72cef6",
    "uniform-warp": "b220a3208cdcffc2",
    "uniform-warp-no-pullback": "24f05e20ab402155",
    "uniform-oracle": "a5ceadd6fec240cb",
    "imaginenav-oracle": "9ad5a7992e5b70b1",
    "imaginenav": "49e77d5b994aae6e",
    "imaginenav-no-pullback": "be2fa4adf46ff685",
}


def test_oracle_perception_jobs_match_the_rows_written_before_perception_was_named() -> None:
    from imaginenav.eval.jobs import config_fingerprint, derive_episode_seed
    from imaginenav.eval.methods import JobConfig, legacy_oracle_job_config, resolve_methods

    names = [f"{m}-oracle-perception" for m in STANDARD_ORACLE_ROWS]
    for name, method in resolve_methods(names).items():
        job = JobConfig(method=method, dataset_root="data/benchmark", resolution=(128, 128)).to_dict()
        stem = name[: -len("-oracle-perception")]
        assert config_fingerprint(legacy_oracle_job_config(job)) == STANDARD_ORACLE_ROWS[stem], name
        if method.planner == "semantic":
            assert config_fingerprint(job) != STANDARD_ORACLE_ROWS[stem]  # the new name's config says "labels"
        # ... and the seeds: both perceptions of a method share the plain name's seed.
        assert derive_episode_seed(0, name, "437") == derive_episode_seed(0, stem, "437")
        assert derive_episode_seed(0, f"{stem}-learned-perception", "437") == derive_episode_seed(0, stem, "437")
