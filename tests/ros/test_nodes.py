"""The agent node and the sim node over loopback DDS: parameters from the same options as the
flags, the turning panorama driven through Twist and odometry, the stale-data stop, an odometry
jump; and (slow) a whole episode that finds its target as the same run without ROS does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imaginenav.core.geometry import wrap_angle

RESOLUTION = (64, 64)
EPISODE = "7"
"""An episode of the shared compact dataset (tests/conftest.py) that the offline stack solves in a few dozen steps."""


def options(dataset, *, max_steps: int = 200, **agent):
    from imaginenav.compose.options import RunOptions
    from imaginenav.ros.options import RosAgentOptions, RosSimOptions

    sim = RosSimOptions(
        dataset=str(dataset),
        episode=EPISODE,
        resolution=RESOLUTION,
        category_topic="camera/category",
        real_time_factor=5.0,
        max_steps=max_steps,
        cmd_timeout=0.2,  # × the speeds below: under half a step (0.1 m, 14°)
    )
    run = RunOptions(proposer="uniform", synthesizer="warp", panorama="turn", max_steps=max_steps)
    fast = dict(max_linear_speed=0.5, max_angular_speed=1.2, max_linear_accel=2.0, max_angular_accel=6.0, write_run_folder=False)
    return sim, run, RosAgentOptions(category_topic="camera/category", **{**fast, **agent})


def assert_same_as_without_ros(run, dataset, metrics) -> None:
    """The same components on the same episode without ROS take the same actions, so get the same metrics."""
    from imaginenav.compose.episode import run_episode

    config = run.run_config()
    config.dataset_root, config.sim.sensor.width, config.sim.sensor.height = str(dataset), *RESOLUTION
    plain = run_episode(config, episode_id=EPISODE, record_images=False)
    plain.close()
    assert (plain.metrics["num_steps"], plain.metrics["success"]) == (metrics["num_steps"], metrics["success"])
    assert plain.metrics["spl"] == pytest.approx(metrics["spl"])


def test_message_builders_round_trip(rclpy_module) -> None:
    from imaginenav.core.types import Intrinsics
    from imaginenav.ros.convert import (
        camera_info_message,
        depth_message,
        image_to_depth,
        image_to_labels,
        image_to_rgb,
        intrinsics_from_camera_info,
        labels_message,
        rgb_message,
        stamp_seconds,
    )

    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 5.0, (5, 7)).astype(np.float32)
    msg = rgb_message(rgb, 12.25, "cam")
    assert stamp_seconds(msg.header.stamp) == 12.25 and msg.encoding == "rgb8"
    np.testing.assert_array_equal(image_to_rgb(msg), rgb)
    np.testing.assert_array_equal(image_to_depth(depth_message(depth, 0.0, "cam", "32FC1"), 0.5, 5.0), depth)
    np.testing.assert_allclose(image_to_depth(depth_message(depth, 0.0, "cam", "16UC1"), 0.5, 5.0), depth, atol=5e-4)
    labels = rng.integers(0, 40, (5, 7)).astype(np.int32)
    np.testing.assert_array_equal(image_to_labels(labels_message(labels, 0.0, "cam")), labels)
    intr = Intrinsics.from_hfov(64, 48, 79.0)
    assert intrinsics_from_camera_info(camera_info_message(intr, 0.0, "cam")) == intr


def test_loop_turns_through_twist_halts_on_stale_data_and_aborts_on_a_jump(builtin_dataset, ros_loop) -> None:
    sim_options, run, agent_options = options(builtin_dataset, sensor_timeout=0.5)
    # --ros-args overrides the value the options (the flags) gave.
    loop = ros_loop(sim_options, run, agent_options, ros_args=["-p", "max_angular_speed:=1.1", "-p", "seed:=4"])
    agent, sim = loop.agent, loop.sim
    assert agent.options.max_angular_speed == 1.1 and agent.run_options.seed == 4
    assert agent.options.max_linear_speed == 0.5  # the options' value where no override is given

    # The sim publishes its goal; the panorama turns go out as Twists and come back as habitat's turns.
    loop.wait(lambda: agent._goal == sim.goal and agent._steps >= 4 and agent.phase == "thinking", 30, "four actions")
    assert all(abs(lin) < 1e-9 and abs(ang) <= 1.1 + 1e-9 for _, lin, ang in loop.twists)  # a turning panorama, under the limit
    executed = sim.env.get_metrics()["num_steps"]
    assert agent._steps - 1 <= executed <= agent._steps  # every action decided was executed, but the one moving now

    # The camera falls silent: the base is stopped, the state says why, no command goes out.
    sim.paused = {"camera"}
    loop.wait(lambda: agent.halted and "camera" in agent.halted, 20, "the stale-data halt")
    loop.wait(lambda: loop.twists[-1][1:] == (0.0, 0.0), 10, "the zero twist")
    halted_at = loop.twists[-1][0]
    loop.wait(lambda: any(s["state"] == "halted" and "camera" in s["why"] for s in loop.states), 10, "the halted state")
    # Halted, the motion under way was snapped: habitat's turns only, 30° each, and the agent's odometry is the sim's.
    loop.wait(lambda: not sim._moving, 10, "the sim to take the zero twist")
    executed = sim.env.get_metrics()["num_steps"]
    x, y, yaw = sim.odometry_pose()
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert wrap_angle(yaw - math.radians(30.0 * executed)) == pytest.approx(0.0, abs=1e-9)
    loop.wait(lambda: abs(agent._odom.yaw - yaw) < 1e-6, 10, "the agent's odometry")
    steps = agent._steps
    loop.wait(lambda: sim.time > 2.0 + max(t for t, _ in sim.frame_walls), 20, "two more simulated seconds")
    assert agent._steps == steps and all((lin, ang) == (0.0, 0.0) for t, lin, ang in loop.twists if t >= halted_at)

    # The camera is back: the agent goes on.
    sim.paused = set()
    loop.wait(lambda: agent._steps >= steps + 2, 30, "two actions after the camera came back")

    # The odometry jumps a metre: zero velocity, the episode ends with a result that says why.
    state = sim.env.agent_state
    state.position = state.position + np.array([1.0, 0.0, 0.0])
    result = loop.wait(lambda: agent.results, 20, "the result after the jump")[0]
    assert result["status"] == "aborted" and "odometry jumped" in result["why"]
    loop.wait(lambda: loop.twists[-1][1:] == (0.0, 0.0), 10, "the zero twist after the jump")
    assert loop.wait(lambda: sim.metrics, 20, "the sim's metrics")["agent_result"]["status"] == "aborted"


@pytest.mark.slow
def test_loop_finds_the_target_as_the_run_without_ros(builtin_dataset, ros_loop, tmp_path) -> None:
    sim_options, run, agent_options = options(builtin_dataset, max_steps=150, write_run_folder=True, out=str(tmp_path / "run"))
    loop = ros_loop(sim_options, run, agent_options)
    metrics = loop.wait(lambda: loop.sim.metrics, 240, "the episode's end")
    assert metrics["success"] == 1.0 and metrics["num_steps"] <= 150
    result = metrics["agent_result"]
    assert result["status"] == "stopped" and result["steps"] == metrics["num_steps"]
    assert (tmp_path / "run" / "index.html").exists() and list((tmp_path / "run" / "cycles").glob("cycle_*.png"))

    assert_same_as_without_ros(run, builtin_dataset, metrics)


@pytest.fixture
def lone_agent(rclpy_module):
    """An agent node on its own context (no sim), and the Twists it published (linear, angular)."""
    from rclpy.context import Context

    from imaginenav.compose.options import RunOptions
    from imaginenav.ros.agent_node import RosAgentNode
    from imaginenav.ros.options import RosAgentOptions

    context = Context()
    rclpy_module.init(context=context)
    made = []

    def make(**options):
        node = RosAgentNode(
            RunOptions(proposer="uniform", panorama="turn"),
            RosAgentOptions(category_topic="camera/category", write_run_folder=False, **options),
            context=context,
        )
        node.twists = []
        publish = node.cmd_pub.publish
        node.cmd_pub.publish = lambda msg: (node.twists.append((msg.linear.x, msg.angular.z)), publish(msg))
        made.append(node)
        return node

    yield make
    for node in made:
        node.destroy()
    context.try_shutdown()


def test_a_decision_slower_than_the_timeout_stops_the_base_and_ends_the_episode(lone_agent) -> None:
    import threading
    import time

    from std_msgs.msg import String

    agent = lone_agent(decision_timeout=0.2)
    agent._on_goal(String(data="find a toilet"))
    assert agent._goal == "toilet" and agent.phase == "waiting"
    hung = threading.Event()
    agent._phase, agent._future, agent._think_start = "thinking", agent._worker.submit(hung.wait), time.monotonic() - 1.0
    agent._tick()
    hung.set()
    result = agent.results[-1]
    assert result["status"] == "aborted" and "decision_timeout" in result["why"] and result["goal"] == "toilet"
    assert agent.twists[-1] == (0.0, 0.0) and agent.phase == "idle"


def test_an_error_in_the_agent_ends_the_episode_not_the_node(lone_agent) -> None:
    from std_msgs.msg import String

    class Failing:
        def act(self, obs):
            raise RuntimeError("the VLM server answered 500")

    agent = lone_agent()
    agent._on_goal(String(data="chair"))
    agent._agent = Failing()
    agent._phase, agent._think_start = "thinking", 0.0
    agent.timings.append({"frame": 0.0, "cycles_before": 0})
    agent._future = agent._worker.submit(agent._act, {})
    agent._future.exception(timeout=5)
    agent._tick()
    assert agent.results[-1]["status"] == "aborted" and "the VLM server answered 500" in agent.results[-1]["why"]
    assert agent.twists[-1] == (0.0, 0.0)
    agent._on_goal(String(data="bed"))  # the node takes the next goal
    assert agent._goal == "bed" and agent.phase == "waiting"


def test_the_oracle_labels_need_the_sims_category_topic(rclpy_module) -> None:
    from rclpy.context import Context

    from imaginenav.compose.options import RunOptions
    from imaginenav.core.errors import OptionError
    from imaginenav.ros.agent_node import RosAgentNode
    from imaginenav.ros.options import RosAgentOptions

    context = Context()
    rclpy_module.init(context=context)
    try:
        with pytest.raises(OptionError, match="--category-topic"):
            RosAgentNode(RunOptions(panorama="turn", detector="semantic"), RosAgentOptions(), context=context)
        with pytest.raises(OptionError, match="--panorama rig needs --rig-cameras"):
            RosAgentNode(RunOptions(panorama="rig"), RosAgentOptions(category_topic="c"), context=context)
        with pytest.raises(OptionError, match="--rig-cameras goes with --panorama rig"):
            RosAgentNode(
                RunOptions(panorama="turn"), RosAgentOptions(category_topic="c", rig_cameras=("a", "b")), context=context
            )
    finally:
        context.try_shutdown()


@pytest.mark.slow
def test_a_rig_of_six_camera_topics_finds_the_target_as_the_run_without_ros(builtin_dataset, ros_loop) -> None:
    import dataclasses

    names = tuple(f"rig/camera_{k}" for k in range(6))
    sim_options, run, agent_options = options(builtin_dataset, max_steps=150)
    sim_options = dataclasses.replace(sim_options, rig_cameras=names)
    agent_options = dataclasses.replace(agent_options, rig_cameras=names)
    run = dataclasses.replace(run, panorama="rig")
    loop = ros_loop(sim_options, run, agent_options)
    assert [topics[0] for topics in loop.agent.cameras] == [f"{n}/color/image_raw" for n in names]
    metrics = loop.wait(lambda: loop.sim.metrics, 240, "the episode's end")
    assert metrics["success"] == 1.0 and metrics["agent_result"]["status"] == "stopped"
    spec = loop.agent._agent.camera_spec
    assert len(spec.rig_headings) == 6 and math.degrees(spec.rig_headings[1]) == pytest.approx(60.0)

    assert_same_as_without_ros(run, builtin_dataset, metrics)


@pytest.mark.slow
@pytest.mark.parametrize("signum", ["SIGINT", "SIGTERM"])
def test_ctrl_c_stops_the_base(rclpy_module, signum: str) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time

    from geometry_msgs.msg import Twist
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    context = Context()
    rclpy_module.init(context=context)
    node = rclpy_module.create_node("listener", context=context)
    twists, states = [], []
    node.create_subscription(Twist, "cmd_vel", lambda m: twists.append((time.monotonic(), m.linear.x, m.angular.z)), 10)
    latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, "imaginenav/state", lambda m: states.append(m.data), latched)  # heard late too
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    command = [sys.executable, "-m", "imaginenav.cli", "ros", "agent", "--proposer", "uniform", "--category-topic", "c"]
    agent = subprocess.Popen(command, env=os.environ, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not states and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert states, "the agent node never published its state"
        interrupted = time.monotonic()
        agent.send_signal(getattr(signal, signum))
        deadline = time.monotonic() + 10
        while agent.poll() is None or (time.monotonic() < deadline and not twists):
            executor.spin_once(timeout_sec=0.05)
        assert agent.returncode == 0, agent.stderr.read()
        assert [(lin, ang) for t, lin, ang in twists if t >= interrupted][:1] == [(0.0, 0.0)]
        assert "stopping the base" in agent.stderr.read()
    finally:
        if agent.poll() is None:
            agent.kill()
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
