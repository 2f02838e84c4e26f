"""The command line's face of a run config: flags (and --config FILE) into the RunConfig."""

from __future__ import annotations

import argparse
import json

import pytest

from imaginenav.compose.config import ComponentSpec, default_sim
from imaginenav.compose.options import add_run_arguments, parse_options, run_options_from_args
from imaginenav.core.flags import add_config_argument


def _parse(argv):
    parser = argparse.ArgumentParser()
    add_config_argument(parser)
    add_run_arguments(parser)
    return run_options_from_args(parser.parse_args(argv))


def test_defaults_are_the_run_configs_defaults():
    config = _parse([]).run_config()
    assert config.dataset_root == "data/builtin" and config.split == "val" and config.env == "builtin"
    assert config.sim == default_sim() and config.agent.panorama == "rig" and config.seed == 0
    assert config.proposer == ComponentSpec("where2imagine") and config.controller == ComponentSpec("geometric")


def test_flags_keep_their_spellings():
    options = _parse(
        [
            "--dataset",
            "d",
            "--split",
            "test",
            "--planner",
            "vlm",
            "--vlm-model",
            "m",
            "--vlm-base-url",
            "http://h/v1",
            "--planner-opt",
            "timeout_s=60",
            "--planner-opt",
            "model=other",
            "--resolution",
            "64",
            "48",
            "--panorama",
            "turn",
            "--max-steps",
            "30",
            "--env-opt",
            'episode_ids=["0"]',
            "--controller",
            "pkg.mod:Ctrl",
            "--seed",
            "3",
        ]
    )
    config = options.run_config()
    assert config.dataset_root == "d" and config.split == "test" and config.seed == 3
    # --vlm-* go to every vlm component; options given per component win.
    assert config.planner == ComponentSpec("vlm", {"base_url": "http://h/v1", "model": "other", "timeout_s": 60})
    assert config.detector == ComponentSpec("learned")  # the default perception: the learned model
    assert config.controller == ComponentSpec("pkg.mod:Ctrl")
    assert (config.sim.sensor.width, config.sim.sensor.height) == (64, 48)
    assert config.sim.sensor.rig_headings_deg == (0.0,) and config.agent.panorama == "turn"
    assert config.sim.max_steps == 30 and config.env_options == {"episode_ids": ["0"]}


def test_config_file_sets_the_same_flags(tmp_path):
    path = tmp_path / "run.yaml"
    path.write_text("planner: random\nplanner_opt:\n  seed: 4\nresolution: [32, 32]\nseed: 9\n")
    from_file = _parse(["--config", str(path)]).run_config()
    from_flags = _parse(
        ["--planner", "random", "--planner-opt", "seed=4", "--resolution", "32", "32", "--seed", "9"]
    ).run_config()
    assert from_file == from_flags
    assert _parse(["--config", str(path), "--seed", "1"]).seed == 1  # flags after the file win


def test_parse_options_reads_json_values_else_text():
    assert parse_options(["a=1", "b=true", "c=[1, 2]", "d=text", "e-f=x=y"]) == {
        "a": 1,
        "b": True,
        "c": [1, 2],
        "d": "text",
        "e_f": "x=y",
    }
    with pytest.raises(ValueError, match="key=value"):
        parse_options(["novalue"])
    assert json.dumps(parse_options(None)) == "{}"


def test_agent_flag_chooses_the_agent_and_only_the_components_it_uses():
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    fbe = run_options_from_args(parser.parse_args(["--agent", "fbe", "--agent-opt", "map_size=200"])).run_config()
    assert fbe.agent_name == "fbe" and fbe.agent_options == {"map_size": 200}
    assert fbe.detector is not None and fbe.detector.name == "learned"
    assert fbe.proposer is None and fbe.synthesizer is None and fbe.planner is None and fbe.controller is None
    assert fbe.run_name("3") == "val_ep3_fbe_s0"
    default = run_options_from_args(parser.parse_args([])).run_config()
    assert default.agent_name == "imaginenav" and default.proposer is not None
    assert default.agent.revisit_radius == 0.75 and default.agent.approach_distance == 0.8
    assert default.run_name("3") == "val_ep3_where2imagine-warp-semantic-geometric_s0"
    with pytest.raises(KeyError, match="unknown agent 'nope'"):
        run_options_from_args(parser.parse_args(["--agent", "nope"]))


def test_agent_opt_sets_the_imaginenav_switches_of_ours():
    """The revisit filter and the approach rule are ours (the paper is silent): --agent-opt turns them."""
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    argv = ["--agent-opt", "revisit_radius=0", "--agent-opt", "approach_distance=1.0", "--panorama", "turn"]
    config = run_options_from_args(parser.parse_args(argv)).run_config()
    assert config.agent.revisit_radius == 0 and config.agent.approach_distance == 1.0 and config.agent.panorama == "turn"
    assert config.agent_options == {}, "the switches live in the typed loop config, recorded in run.json"
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['imagine'\] for the imaginenav agent"):
        run_options_from_args(parser.parse_args(["--agent-opt", "imagine=false"])).run_config()


def test_memory_is_one_flag_for_the_imaginenav_agent_and_refused_for_others():
    from imaginenav.compose.options import UnusedFlagError

    keyframes = _parse(["--memory", "keyframes"]).run_config().agent
    assert keyframes.memory == "keyframes" and keyframes.confirm_stop is True
    # An --agent-opt of the same key wins over --memory's.
    assert _parse(["--memory", "keyframes", "--agent-opt", "confirm_stop=false"]).run_config().agent.confirm_stop is False
    assert _parse([]).run_config().agent.memory == "revisit"  # the default, unchanged
    with pytest.raises(UnusedFlagError, match="the fbe agent has no memory"):
        _parse(["--agent", "fbe", "--memory", "none"])


def test_perception_flag_picks_the_detector_and_the_planners_semantics():
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    default = run_options_from_args(parser.parse_args([])).run_config()
    assert default.detector == ComponentSpec("learned") and "semantics" not in default.planner.options
    oracle = run_options_from_args(parser.parse_args(["--perception", "oracle"])).run_config()
    assert oracle.detector == ComponentSpec("semantic") and oracle.planner == ComponentSpec("semantic", {"semantics": "labels"})
    # An explicit choice wins: a VLM detector stays; --planner-opt semantics=... stays.
    mixed = run_options_from_args(
        parser.parse_args(["--perception", "oracle", "--detector", "vlm", "--planner-opt", "semantics=learned"])
    ).run_config()
    assert mixed.detector.name == "vlm" and mixed.planner.options == {"semantics": "learned"}


def test_eval_methods_name_their_perception_and_refuse_the_flag():
    from imaginenav.compose.options import UnusedFlagError
    from imaginenav.eval.cli import EvalOptions, evaluate

    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    run = run_options_from_args(parser.parse_args(["--perception", "oracle"]))
    with pytest.raises(UnusedFlagError, match="<method>-oracle-perception"):
        evaluate(run, EvalOptions(methods="imaginenav", out="/nonexistent/out"), given={"perception"})
