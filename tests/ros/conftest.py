"""The ROS 2 loop in one process: the sim node and the agent node on two rclpy contexts (two DDS
participants, talking over loopback DDS), each spun in its own thread, on a domain id of this
test run's own, discovery limited to this machine."""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

INSTALL = "pip install imaginenav[ros]  (or: pip install -e '.[ros]')"


@pytest.fixture(scope="session")
def rclpy_module() -> Any:
    """rclpy, with discovery on this machine only and a domain id of this run's own; skipped with
    the install command when the extra is missing."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))  # 1..100: a run's own DDS domain
    try:
        from imaginenav.ros import require_rclpy

        return require_rclpy()
    except ImportError as exc:
        pytest.skip(f"the ROS 2 tests need the ros extra: {INSTALL} ({exc})")


def wait_for(condition: Callable[[], Any], timeout: float, what: str) -> Any:
    """Poll ``condition`` until it is truthy (returned); fail naming ``what`` after ``timeout`` wall seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


class Loop:
    """Sim and agent nodes spinning; ``twists`` and ``states`` what a listener on the agent's side heard."""

    def __init__(self, rclpy: Any, sim_options: Any, run_options: Any, agent_options: Any, ros_args: list[str] | None = None):
        from geometry_msgs.msg import Twist
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        from imaginenav.ros.agent_node import RosAgentNode
        from imaginenav.ros.sim_node import RosSimNode

        self.contexts = [Context(), Context()]
        for context in self.contexts:
            rclpy.init(context=context)
        self.sim = RosSimNode(sim_options, context=self.contexts[0])
        self.agent = RosAgentNode(run_options, agent_options, context=self.contexts[1], use_sim_time=True, ros_args=ros_args)
        self.twists: list[tuple[float, float, float]] = []
        self.states: list[dict[str, Any]] = []
        self.agent.node.create_subscription(Twist, agent_options.cmd_vel_topic, self._on_twist, 100)
        self.agent.node.create_subscription(
            String, agent_options.state_topic, lambda m: self.states.append(json.loads(m.data)), 100
        )
        self._stop = False
        self.executors = []
        self.threads = []
        for node in (self.sim.node, self.agent.node):
            executor = SingleThreadedExecutor(context=node.context)
            executor.add_node(node)
            thread = threading.Thread(target=self._spin, args=(executor,), daemon=True)
            self.executors.append(executor)
            self.threads.append(thread)
        for thread in self.threads:
            thread.start()

    wait = staticmethod(wait_for)

    def _on_twist(self, msg: Any) -> None:
        self.twists.append((time.monotonic(), float(msg.linear.x), float(msg.angular.z)))

    def _spin(self, executor: Any) -> None:
        while not self._stop:
            executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self._stop = True
        for thread in self.threads:
            thread.join(timeout=5)
        self.agent.destroy()
        self.sim.destroy()
        for executor, context in zip(self.executors, self.contexts):
            executor.shutdown()
            context.try_shutdown()


@pytest.fixture
def ros_loop(rclpy_module: Any) -> Iterator[Callable[..., Loop]]:
    """A factory of :class:`Loop`; every loop made is closed after the test."""
    loops: list[Loop] = []

    def make(*args: Any, **kwargs: Any) -> Loop:
        loops.append(Loop(rclpy_module, *args, **kwargs))
        return loops[-1]

    yield make
    for loop in loops:
        loop.close()
