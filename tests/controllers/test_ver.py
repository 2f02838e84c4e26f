"""The VER PointNav controller: habitat-baselines' key layout, checkpoint reading, acting."""

from __future__ import annotations

import math
import pickle
import sys
import types

import numpy as np
import pytest
import torch

from imaginenav.controllers.ver import (
    PointNavResNetPolicy,
    VERCheckpointError,
    VERControllerConfig,
    VERPointNavController,
    load_pointnav_state_dict,
    preprocess_depth,
)
from imaginenav.core.geometry import RelativePose, gps_compass
from imaginenav.core.protocols import PointGoalController
from imaginenav.core.types import Action


def _habitat_baselines_keys() -> list[tuple[str, tuple[int, ...]]]:
    """(key, shape) of habitat-baselines' PointNavResNetPolicy as VLFM configures it.

    Written from habitat-baselines' source, not from our module: PointNavResNetNet registers
    prev_action_embedding = Embedding(4 + 1, 32), tgt_embeding = Linear(2 + 1, 32), visual_encoder =
    ResNetEncoder(resnet18(1, 32, 16)) with compression Conv2d(256, 128, 3) + GroupNorm(1, 128)
    (2048 / ceil(112 / 32)^2 = 128 channels), visual_fc = [Flatten, Linear(2048, 512), ReLU],
    state_encoder = LSTMStateEncoder(512 + 32 + 32, 512, 2); NetPolicy adds
    action_distribution = CategoricalNet(512, 4) (.linear) and critic = CriticHead(512) (.fc).
    """
    keys: list[tuple[str, tuple[int, ...]]] = [
        ("net.prev_action_embedding.weight", (5, 32)),
        ("net.tgt_embeding.weight", (32, 3)),
        ("net.tgt_embeding.bias", (32,)),
        ("net.visual_encoder.backbone.conv1.0.weight", (32, 1, 7, 7)),
        ("net.visual_encoder.backbone.conv1.1.weight", (32,)),
        ("net.visual_encoder.backbone.conv1.1.bias", (32,)),
    ]
    inplanes = 32
    for layer, planes in ((1, 32), (2, 64), (3, 128), (4, 256)):
        for block in (0, 1):
            p = f"net.visual_encoder.backbone.layer{layer}.{block}"
            cin = inplanes if block == 0 else planes
            keys += [
                (f"{p}.convs.0.weight", (planes, cin, 3, 3)),
                (f"{p}.convs.1.weight", (planes,)),
                (f"{p}.convs.1.bias", (planes,)),
                (f"{p}.convs.3.weight", (planes, planes, 3, 3)),
                (f"{p}.convs.4.weight", (planes,)),
                (f"{p}.convs.4.bias", (planes,)),
            ]
            if block == 0 and layer > 1:
                keys += [
                    (f"{p}.downsample.0.weight", (planes, inplanes, 1, 1)),
                    (f"{p}.downsample.1.weight", (planes,)),
                    (f"{p}.downsample.1.bias", (planes,)),
                ]
        inplanes = planes
    keys += [
        ("net.visual_encoder.compression.0.weight", (128, 256, 3, 3)),
        ("net.visual_encoder.compression.1.weight", (128,)),
        ("net.visual_encoder.compression.1.bias", (128,)),
        ("net.visual_fc.1.weight", (512, 2048)),
        ("net.visual_fc.1.bias", (512,)),
    ]
    for layer in (0, 1):
        keys += [
            (f"net.state_encoder.rnn.weight_ih_l{layer}", (2048, 576 if layer == 0 else 512)),
            (f"net.state_encoder.rnn.weight_hh_l{layer}", (2048, 512)),
            (f"net.state_encoder.rnn.bias_ih_l{layer}", (2048,)),
            (f"net.state_encoder.rnn.bias_hh_l{layer}", (2048,)),
        ]
    keys += [
        ("action_distribution.linear.weight", (4, 512)),
        ("action_distribution.linear.bias", (4,)),
        ("critic.fc.weight", (1, 512)),
        ("critic.fc.bias", (1,)),
    ]
    return keys


def _vlfm_policy(seed: int = 0) -> PointNavResNetPolicy:
    torch.manual_seed(seed)
    return PointNavResNetPolicy(num_actions=4, hidden_size=512, num_recurrent_layers=2, rnn_type="LSTM")


def _obs(depth_value: float = 2.0, gps=(0.0, 0.0), compass: float = 0.0, shape=(48, 64)) -> dict:
    rng = np.random.default_rng(int(depth_value * 100))
    depth = np.clip(depth_value + 0.3 * rng.standard_normal(shape), 0.5, 5.0).astype(np.float32)[..., None]
    return {"depth": depth, "gps": np.asarray(gps, np.float32), "compass": np.array([compass], np.float32)}


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("ver") / "pointnav_weights.pth"
    torch.save({"state_dict": _vlfm_policy().state_dict()}, path)
    return str(path)


def test_state_dict_keys_and_shapes_are_habitat_baselines():
    ours = [(k, tuple(v.shape)) for k, v in _vlfm_policy().state_dict().items()]
    assert ours == _habitat_baselines_keys()


def test_checkpoint_loads_and_acts(checkpoint):
    controller = VERPointNavController(checkpoint, device="cpu")
    assert isinstance(controller, PointGoalController)
    original = _vlfm_policy().state_dict()
    for key, value in controller.policy.state_dict().items():
        assert torch.equal(value, original[key]), key
    controller.reset(RelativePose(0.0, 3.0, 0.0), _obs())
    action = controller.act(_obs())
    assert action is None or action in (Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)


def test_acting_is_deterministic_and_reset_clears_memory(checkpoint):
    config = VERControllerConfig(stop_on_policy_stop=False)
    controller = VERPointNavController(checkpoint, config=config)
    goal = RelativePose(1.0, 4.0, 0.0)

    def run() -> list:
        controller.reset(goal, _obs())
        return [controller.act(_obs(1.0 + 0.4 * i)) for i in range(4)]

    first, second = run(), run()
    assert first == second
    assert all(a in (1, 2, 3) for a in first)


def test_hidden_state_evolves(checkpoint):
    controller = VERPointNavController(checkpoint)
    controller.reset(RelativePose(0.0, 4.0), _obs())
    controller.act(_obs())
    h1 = controller._hidden.clone()
    controller.act(_obs())
    assert controller._hidden.shape == (4, 1, 512)  # habitat's (layers * 2, N, hidden): h then c
    assert not torch.equal(h1, controller._hidden)


def test_reached_goal_returns_none_without_stepping(checkpoint):
    controller = VERPointNavController(checkpoint)
    controller.reset(RelativePose(0.1, 0.2, 0.0), _obs())
    assert controller.act(_obs()) is None
    assert controller.status == "reached"


def test_goal_is_tracked_by_odometry(checkpoint):
    controller = VERPointNavController(checkpoint)
    # Start 1 m right of the origin facing -z; the goal 2 m ahead of it.
    start = _obs(gps=(0.0, 1.0))
    controller.reset(RelativePose(0.0, 2.0, 0.0), start)
    # The agent walked 1.9 m forward: the goal is 0.1 m ahead, so it is reached.
    gps, compass = gps_compass([0, 0, 0], 0.0, [1.0, 0.0, -1.9], 0.0)
    assert controller.act(_obs(gps=gps, compass=compass)) is None
    # Turned left by 90° at the start point: the goal is now 2 m to the right.
    controller.reset(RelativePose(0.0, 2.0, 0.0), start)
    rel = controller.goal_in_agent_frame(_obs(gps=(0.0, 1.0), compass=math.pi / 2))
    assert rel.dx == pytest.approx(2.0, abs=1e-6) and rel.dy == pytest.approx(0.0, abs=1e-6)


def test_goal_without_reset_obs_is_anchored_at_first_act(checkpoint):
    controller = VERPointNavController(checkpoint)
    controller.reset(RelativePose(0.0, 0.1, 0.0))
    assert controller.act(_obs(gps=(5.0, 5.0), compass=1.0)) is None


def test_policy_stop_ends_subgoal(tmp_path):
    policy = _vlfm_policy()
    with torch.no_grad():
        policy.action_distribution.linear.weight.zero_()
        policy.action_distribution.linear.bias.copy_(torch.tensor([10.0, 0.0, 0.0, 0.0]))
    path = tmp_path / "stop.pth"
    torch.save({"state_dict": policy.state_dict()}, path)
    controller = VERPointNavController(path)
    controller.reset(RelativePose(0.0, 3.0), _obs())
    assert controller.act(_obs()) is None and controller.status == "policy_stop"
    controller = VERPointNavController(path, config=VERControllerConfig(stop_on_policy_stop=False))
    controller.reset(RelativePose(1.0, 3.0), _obs())  # goal to the right (dx > 0)
    assert controller.act(_obs()) == Action.TURN_RIGHT


def test_step_budget_gives_up(checkpoint):
    controller = VERPointNavController(checkpoint, config=VERControllerConfig(max_steps=3, stop_on_policy_stop=False))
    controller.reset(RelativePose(0.0, 10.0), _obs())
    actions = [controller.act(_obs()) for _ in range(4)]
    assert all(a is not None for a in actions[:3])
    assert actions[3] is None and controller.status == "budget"


def test_missing_checkpoint_is_a_clear_error(tmp_path):
    with pytest.raises(VERCheckpointError, match="not found"):
        VERPointNavController(tmp_path / "nope.pth")


def test_habitat_baselines_checkpoint_with_config_and_prefix_loads_without_its_packages(tmp_path, monkeypatch):
    # A stand-in for habitat-baselines' pickled omegaconf config, from a module that then disappears.
    fake = types.ModuleType("fake_omegaconf_mod")

    class DictConfig:  # noqa: D401 - a stand-in
        def __init__(self, content):
            self._content = content

    DictConfig.__module__ = "fake_omegaconf_mod"
    DictConfig.__qualname__ = "DictConfig"
    fake.DictConfig = DictConfig
    monkeypatch.setitem(sys.modules, "fake_omegaconf_mod", fake)
    state = {f"actor_critic.{k}": v for k, v in _vlfm_policy(1).state_dict().items()}
    path = tmp_path / "ckpt.pth"
    torch.save({"state_dict": state, "config": DictConfig({"habitat": {"seed": 1}}), "extra_state": {"step": 7}}, path)
    monkeypatch.delitem(sys.modules, "fake_omegaconf_mod")
    loaded = load_pointnav_state_dict(path)
    assert set(loaded) == {k for k, _ in _habitat_baselines_keys()}
    assert torch.equal(loaded["net.tgt_embeding.weight"], _vlfm_policy(1).state_dict()["net.tgt_embeding.weight"])


def test_bare_state_dict_without_critic_loads(tmp_path):
    state = {k: v for k, v in _vlfm_policy().state_dict().items() if not k.startswith("critic.")}
    path = tmp_path / "bare.pth"
    torch.save(state, path)
    VERPointNavController(path)


def test_mismatched_checkpoint_names_the_problem(tmp_path):
    state = _vlfm_policy().state_dict()
    state["net.visual_fc.1.weight"] = torch.zeros(512, 1024)
    path = tmp_path / "bad.pth"
    torch.save({"state_dict": state}, path)
    with pytest.raises(VERCheckpointError, match="net.visual_fc.1.weight"):
        VERPointNavController(path)
    path.write_bytes(pickle.dumps([1, 2, 3], protocol=2))
    with pytest.raises(VERCheckpointError):
        VERPointNavController(path)


def test_depth_preprocessing():
    config = VERControllerConfig(min_depth=0.5, max_depth=5.0)
    depth = np.full((480, 640, 1), 2.75, np.float32)
    depth[:, :320] = 0.5
    t = preprocess_depth(depth, config)
    assert t.shape == (1, 224, 224, 1)
    assert float(t[0, 100, 10, 0]) == pytest.approx(0.0)
    assert float(t[0, 100, 200, 0]) == pytest.approx(0.5)
    assert float(t.max()) <= 1.0 and float(t.min()) >= 0.0
    with pytest.raises(ValueError, match="depth must be"):
        preprocess_depth(np.zeros((4, 4, 3)), config)


def test_backbone_gets_contiguous_nchw_input(checkpoint):
    # A permuted (channels-last) depth tensor sends CPU convolutions down a path ~100x slower.
    controller = VERPointNavController(checkpoint)
    seen = []
    hook = controller.policy.net.visual_encoder.backbone.conv1.register_forward_pre_hook(
        lambda module, args: seen.append((tuple(args[0].shape), args[0].is_contiguous()))
    )
    try:
        controller.reset(RelativePose(0.0, 5.0), _obs())
        controller.act(_obs(shape=(480, 640)))
    finally:
        hook.remove()
    assert seen == [((1, 1, 112, 112), True)]


class _RunsCodeWhenUnpickled:
    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        import os

        return (os.system, (f"touch {self.marker}",))


def test_checkpoint_reader_runs_no_foreign_code(tmp_path):
    marker = tmp_path / "executed"
    path = tmp_path / "hostile.pth"
    torch.save({"state_dict": _vlfm_policy().state_dict(), "config": _RunsCodeWhenUnpickled(str(marker))}, path)
    state = load_pointnav_state_dict(path)
    assert "net.tgt_embeding.weight" in state
    assert not marker.exists()


def test_observations_without_odometry_are_a_clear_error(checkpoint):
    controller = VERPointNavController(checkpoint)
    with pytest.raises(KeyError, match="'gps' and 'compass'"):
        controller.reset(RelativePose(0.0, 2.0), {"depth": np.ones((4, 4, 1), np.float32)})
    with pytest.raises(RuntimeError, match="before reset"):
        VERPointNavController(checkpoint).act(_obs())


def test_the_ver_controllers_status_reaches_the_agents_record_and_log(checkpoint, caplog):
    """The agent reads the controller's ``status``, which the VER controller sets (``budget`` here:
    the sub-goal is 2 m away and the budget two steps): the cycle records it and the log says it."""
    from imaginenav.agents.imaginenav import ImagineNavAgent, ImagineNavAgentConfig
    from imaginenav.core.observations import CameraSpec, camera_key
    from imaginenav.core.protocols import Proposal, ViewSynthesizer, WaypointProposer
    from imaginenav.core.types import Decision, Intrinsics

    headings = tuple(math.radians(h) for h in (0, 60, 120, 180, 240, 300))
    spec = CameraSpec(Intrinsics.from_hfov(16, 16, 79.0), rig_headings=headings)

    class TwoMetresAhead(WaypointProposer):
        def propose(self, views):
            return [Proposal(RelativePose(0.0, 2.0, 0.0)) for _ in views]

    class Same(ViewSynthesizer):
        has_semantics = False

        def imagine(self, view, pose):
            return view

    class First:
        def choose(self, target, options):
            return Decision(choice=0, reason="first")

    class NoDetection:
        def detect(self, target, views):
            return []

    controller = VERPointNavController(checkpoint, config=VERControllerConfig(max_steps=2, stop_on_policy_stop=False))
    agent = ImagineNavAgent(
        ImagineNavAgentConfig(),
        spec,
        proposer=TwoMetresAhead(),
        synthesizer=Same(),
        planner=First(),
        detector=NoDetection(),
        controller=controller,
        target_name="bed",
    )
    obs = {"gps": np.zeros(2, np.float32), "compass": np.zeros(1, np.float32), "objectgoal": np.array([1])}
    for k in range(6):
        obs[camera_key("rgb", k)] = np.zeros((16, 16, 3), np.uint8)
        obs[camera_key("depth", k)] = np.full((16, 16, 1), 3.0, np.float32)
    agent.reset()
    with caplog.at_level("INFO"):
        for _ in range(4):
            agent.act(obs)  # the agent does not move: odometry keeps the sub-goal 2 m ahead
            if agent.history and agent.history[0].controller:
                break
    assert agent.history[0].controller == {"status": "budget", "steps": 2}
    assert "the controller ended the sub-goal budget after 2 steps" in caplog.text
    assert "VER controller gave up after 2 steps" in caplog.text
