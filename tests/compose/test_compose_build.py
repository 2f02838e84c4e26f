"""Building a run: components by name (an unknown name lists the known ones), a user's ``module:Class``."""

from __future__ import annotations

import sys

import pytest

from imaginenav.compose.build import build_agent, build_env
from imaginenav.compose.config import ComponentSpec, RunConfig
from imaginenav.compose.episode import run_episode
from imaginenav.compose.registry import AGENTS, CONTROLLERS, DETECTORS, ENVS, PLANNERS, PROPOSERS, SYNTHESIZERS
from imaginenav.core.protocols import Planner, ViewSynthesizer
from imaginenav.core.registry import UnknownComponentError
from imaginenav.core.types import Decision
from imaginenav.world.config import SensorConfig, SimConfig

REGISTRIES = {
    "proposer": PROPOSERS,
    "synthesizer": SYNTHESIZERS,
    "planner": PLANNERS,
    "detector": DETECTORS,
    "controller": CONTROLLERS,
    "env": ENVS,
    "agent": AGENTS,
}


class RecordingPlanner(Planner):
    """A user's planner: always the first option; remembers its options, calls and the env it was bound to.
    It subclasses the Protocol, so it inherits ``needs_semantics = False``."""

    def __init__(self, label: str = "default") -> None:
        self.label = label
        self.calls: list[tuple[str, int]] = []
        self.bound_to = None

    def bind(self, env) -> None:
        self.bound_to = env

    def choose(self, target: str, options) -> Decision:
        self.calls.append((target, len(options)))
        return Decision(choice=0, reason=f"{self.label}: the first one")


USER_PLANNER = f"{__name__}:RecordingPlanner"


def test_user_planner_is_importable_by_its_module_path():
    # Composition imports "module:Class"; this module must be importable under its own name.
    assert sys.modules[__name__].RecordingPlanner is RecordingPlanner
    assert PLANNERS.resolve(USER_PLANNER) is RecordingPlanner


def _env(root, max_steps: int = 500):
    from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv

    sensor = SensorConfig(width=64, height=64, rig_headings_deg=SensorConfig.panorama_headings(6))
    return BuiltinNavEnv(BuiltinEnvConfig(dataset_root=str(root), split="val", sim=SimConfig(sensor=sensor, max_steps=max_steps)))


def _config(root, **specs) -> RunConfig:
    base = {
        "proposer": ComponentSpec("uniform"),
        "synthesizer": ComponentSpec("oracle"),
        "planner": ComponentSpec("semantic"),
        "detector": ComponentSpec("semantic"),
        "controller": ComponentSpec("geometric"),
    }
    base.update(specs)
    return RunConfig(dataset_root=str(root), split="val", **base)


@pytest.mark.parametrize("kind", list(REGISTRIES))
def test_unknown_name_lists_every_known_name(kind):
    registry = REGISTRIES[kind]
    with pytest.raises(UnknownComponentError) as info:
        registry.resolve("nope")
    message = str(info.value)
    assert "\n" not in message
    assert f"unknown {kind} 'nope'" in message
    assert registry.names() and all(name in message for name in registry.names())
    assert "module:Class" in message


@pytest.fixture(scope="module")
def env(builtin_dataset):
    """An env for building agents (never reset here, so no renderer is made)."""
    env = _env(builtin_dataset)
    yield env
    env.close()


@pytest.mark.parametrize("kind", ["proposer", "synthesizer", "planner", "detector", "controller"])
def test_build_agent_with_an_unknown_component_names_the_choices(builtin_dataset, env, kind):
    with pytest.raises(UnknownComponentError) as info:
        build_agent(_config(builtin_dataset, **{kind: ComponentSpec("nope")}), env)
    assert all(name in str(info.value) for name in REGISTRIES[kind].names())


def test_build_env_with_an_unknown_env_names_the_choices(builtin_dataset):
    with pytest.raises(UnknownComponentError, match="builtin.*habitat|habitat.*builtin"):
        build_env(RunConfig(env="nope", dataset_root=str(builtin_dataset)))


def test_unknown_option_of_a_known_component_names_the_known_options(builtin_dataset, env):
    with pytest.raises(ValueError, match=r"unknown option.*'no_such_option'.*min_target_pixels"):
        build_agent(_config(builtin_dataset, planner=ComponentSpec("semantic", {"no_such_option": 1})), env)


def test_user_component_as_module_class_is_built_with_its_options_and_bound(builtin_dataset, env):
    agent = build_agent(_config(builtin_dataset, planner=ComponentSpec(USER_PLANNER, {"label": "mine"})), env)
    assert type(agent.planner) is RecordingPlanner
    assert agent.planner.label == "mine"
    assert agent.planner.bound_to is env


@pytest.mark.gl
def test_user_planner_drives_the_agent_in_an_episode(builtin_dataset):
    """The user's planner is the one asked in every planning cycle of a real episode."""
    env = _env(builtin_dataset, max_steps=30)
    try:
        hidden = [e for e in env.episodes if not e.info.get("goal_visible_from_start", True)]
        assert hidden, "the fixture dataset has no episode whose goal is out of sight at the start"
        episode = hidden[0]
        config = _config(builtin_dataset, planner=ComponentSpec(USER_PLANNER, {"label": "mine"}))
        result = run_episode(config, env=env, episode_id=str(episode.episode_id), record_images=False)
        agent = result.agent
        assert type(agent.planner) is RecordingPlanner
        decided = [c for c in agent.history if c.decision.get("choice") is not None]
        assert decided, "no planning cycle ran"
        assert len(agent.planner.calls) == len(decided)
        assert all(target == episode.object_category and 1 <= n <= 6 for target, n in agent.planner.calls)
        assert all(c.decision["reason"] == "mine: the first one" for c in decided)
        assert result.metrics["num_steps"] <= 30
    finally:
        env.close()


class SynthesizerWithoutSemantics(ViewSynthesizer):
    """Like a diffusion server: images only."""

    has_semantics = False

    def imagine(self, view, pose):  # pragma: no cover - never reached
        return view


def test_semantic_planner_refuses_a_synthesizer_without_semantics():
    from types import SimpleNamespace

    from imaginenav.core.observations import CameraSpec
    from imaginenav.core.types import Intrinsics

    env = SimpleNamespace(camera_spec=CameraSpec(Intrinsics.from_hfov(32, 32, 79.0)), category_table={"bed": 2})
    synthesizer = ComponentSpec(f"{__name__}:SynthesizerWithoutSemantics")
    # Reading labels (oracle perception) needs them; the default (learned) reads the imagined RGB.
    labels = RunConfig(
        proposer=ComponentSpec("uniform"), synthesizer=synthesizer, planner=ComponentSpec("semantic", {"semantics": "labels"})
    )
    with pytest.raises(ValueError, match="semantic channel"):
        build_agent(labels, env)
    assert build_agent(RunConfig(proposer=ComponentSpec("uniform"), synthesizer=synthesizer), env).planner.segmenter is not None


class PlannerWithoutDeclarations:
    """A user's planner that neither subclasses ``Planner`` nor declares ``needs_semantics``."""

    def choose(self, target, options) -> Decision:  # pragma: no cover - never reached
        return Decision(choice=0)


def test_a_component_that_does_not_implement_its_protocol_is_refused_naming_what_it_lacks():
    from types import SimpleNamespace

    from imaginenav.core.observations import CameraSpec
    from imaginenav.core.types import Intrinsics

    env = SimpleNamespace(camera_spec=CameraSpec(Intrinsics.from_hfov(32, 32, 79.0)), category_table={"bed": 2})
    config = RunConfig(proposer=ComponentSpec("uniform"), planner=ComponentSpec(f"{__name__}:PlannerWithoutDeclarations"))
    with pytest.raises(TypeError, match=r"does not implement Planner: it lacks needs_semantics"):
        build_agent(config, env)


# ------------------------------------------------------------------------------------ agents by name
class StoppingAgent:
    """A user's agent (``module:Class``): STOP at once; remembers its options and its env."""

    def __init__(self, patience: int = 0) -> None:
        self.patience = patience
        self.bound_to = None
        self.resets = 0

    def bind(self, env) -> None:
        self.bound_to = env

    def reset(self) -> None:
        self.resets += 1

    def act(self, observations) -> dict:
        return {"action": 0}


def _fake_env():
    from types import SimpleNamespace

    from imaginenav.core.observations import CameraSpec
    from imaginenav.core.types import Intrinsics

    return SimpleNamespace(camera_spec=CameraSpec(Intrinsics.from_hfov(32, 32, 79.0)), category_table={"bed": 2}, max_steps=7)


def test_user_agent_as_module_class_is_built_with_its_options_and_bound():
    env = _fake_env()
    config = RunConfig(
        agent_name=f"{__name__}:StoppingAgent",
        agent_options={"patience": 3},
        proposer=None,
        synthesizer=None,
        planner=None,
        detector=None,
        controller=None,
    )
    agent = build_agent(config, env)
    assert type(agent) is StoppingAgent and agent.patience == 3 and agent.bound_to is env


def test_random_agent_by_name_stops_at_the_envs_step_limit():
    from imaginenav.agents.baselines import RandomAgent

    config = RunConfig(agent_name="random", seed=5, proposer=None, synthesizer=None, planner=None, detector=None, controller=None)
    agent = build_agent(config, _fake_env())
    assert type(agent) is RandomAgent and agent.seed == 5 and agent.max_steps == 7


def test_fbe_agent_by_name_gets_the_named_detector_only():
    from imaginenav.agents.fbe import FrontierExplorationAgent
    from imaginenav.detectors.semantic import SemanticDetector

    config = RunConfig(
        agent_name="fbe", proposer=None, synthesizer=None, planner=None, detector=ComponentSpec("semantic"), controller=None
    )
    agent = build_agent(config, _fake_env())
    assert type(agent) is FrontierExplorationAgent and type(agent.detector) is SemanticDetector


def test_imaginenav_agent_without_a_named_component_says_which():
    config = RunConfig(planner=None)
    with pytest.raises(ValueError, match="needs a planner"):
        build_agent(config, _fake_env())


def test_unknown_agent_names_the_choices():
    with pytest.raises(UnknownComponentError) as info:
        build_agent(RunConfig(agent_name="nope"), _fake_env())
    assert all(name in str(info.value) for name in ("imaginenav", "fbe", "random"))


@pytest.mark.gl
def test_user_agent_runs_an_episode_through_the_one_loop(builtin_dataset):
    env = _env(builtin_dataset, max_steps=30)
    try:
        config = RunConfig(dataset_root=str(builtin_dataset), agent_name=f"{__name__}:StoppingAgent")
        run = run_episode(config, env=env, episode_id=str(env.episodes[0].episode_id))
        assert run.agent.resets == 1 and run.agent.bound_to is env
        assert run.metrics["num_steps"] == 1 and not run.owns_env
    finally:
        env.close()
