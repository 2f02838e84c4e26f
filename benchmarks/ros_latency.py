"""Latency over DDS of ``imaginenav ros agent`` driving ``imaginenav ros sim``: from the sensor
message to the command it leads to, per driving step and per planning cycle (median and p90).

Two processes on this machine, as on a robot: the sim node (a child process, the built-in world,
``/clock`` at ``--real-time-factor``) and the agent node (this process, ``use_sim_time``), over
Fast DDS with discovery limited to localhost on a domain id of the run's own. The episode is one
of a small built-in dataset (compact houses, made in a temporary folder unless ``--dataset``), the
offline components (uniform proposals, warping, the semantic planner and detector on the sim's
oracle category image, the geometric controller), one camera turning for the panorama.

Figures (wall clock, both processes read the same one):

* ``sensor_to_command``: from the sim publishing the colour frame an action was decided on to the
  agent publishing that action's first ``Twist`` (or its result, for STOP): the DDS transport,
  pairing, the wait for the control tick, the decision. ``driving`` steps are the actions whose
  decision ran no planning cycle (the controller's steps, the panorama's turns, the approach);
  ``planning`` the ones that did (proposals, imagination, the planner).
* ``decision``: the agent's ``act`` alone, the same split.
* ``frame_transport``: a colour frame (and its depth) from the sim's publish to a plain
  subscriber's callback in the agent's process.

    .venv/bin/python benchmarks/ros_latency.py                       # ~2 min at 256x256, real time
    .venv/bin/python benchmarks/ros_latency.py --resolution 128 128 --real-time-factor 4
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

logger = logging.getLogger("ros_latency")


def _sim_options(args: argparse.Namespace) -> Any:
    from imaginenav.ros.options import RosSimOptions

    return RosSimOptions(
        dataset=str(args.dataset),
        episode=args.episodes.split(",")[0],
        resolution=tuple(args.resolution),
        category_topic="camera/category",
        real_time_factor=args.real_time_factor,
        max_steps=args.max_steps,
        exit_after_episode=True,
    )


def sim_child(args: argparse.Namespace) -> int:
    """The sim node until the episode's metrics are out; then its frames' publish times and the metrics to ``--out``."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from imaginenav.ros.sim_node import RosSimNode

    rclpy.init()
    node = RosSimNode(_sim_options(args))
    executor = SingleThreadedExecutor()
    executor.add_node(node.node)
    deadline = time.monotonic() + args.timeout
    while not node.done and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    for _ in range(20):  # let the metrics go out
        executor.spin_once(timeout_sec=0.01)
    Path(args.out).write_text(json.dumps({"frames": list(node.frame_walls), "metrics": node.metrics}))
    node.destroy()
    rclpy.try_shutdown()
    return 0


def _stats(values: list[float]) -> dict[str, float]:
    if not values:
        return {"n": 0}
    a = np.asarray(values) * 1000.0
    return {"n": len(values), "median_ms": round(float(np.median(a)), 1), "p90_ms": round(float(np.percentile(a, 90)), 1)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, default=None, help="built-in dataset folder (default: a compact one, made)")
    parser.add_argument("--episodes", default="7,1,2", help="episode ids, comma-separated (one sim child each)")
    parser.add_argument("--resolution", type=int, nargs=2, default=(256, 256), metavar=("W", "H"))
    parser.add_argument("--real-time-factor", type=float, default=1.0)
    parser.add_argument("--max-steps", type=int, default=150)
    parser.add_argument("--timeout", type=float, default=600.0, help="wall seconds before giving up")
    parser.add_argument("--sim-child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if args.sim_child:
        return sim_child(args)

    load_before = os.getloadavg()[0]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    with tempfile.TemporaryDirectory() as tmp:
        if args.dataset is None:
            from imaginenav.world.dataset import make_dataset
            from imaginenav.world.house_config import HouseConfig

            args.dataset = Path(tmp) / "data"
            make_dataset(
                args.dataset,
                split="val",
                num_houses=2,
                episodes_per_house=4,
                seed=0,
                house_config=HouseConfig.compact(),
                progress=False,
            )
        latency: dict[str, list[float]] = {"driving": [], "planning": []}
        decision: dict[str, list[float]] = {"driving": [], "planning": []}
        frame_transport: list[float] = []
        episodes = []
        import rclpy

        rclpy.init()
        for episode in args.episodes.split(","):
            args.episode = episode
            out = Path(tmp) / f"sim_{episode}.json"
            child = [
                sys.executable,
                __file__,
                "--sim-child",
                "--out",
                str(out),
                "--dataset",
                str(args.dataset),
                "--episodes",
                episode,
            ]
            child += ["--resolution", *map(str, args.resolution), "--real-time-factor", str(args.real_time_factor)]
            child += ["--max-steps", str(args.max_steps), "--timeout", str(args.timeout)]
            sim = subprocess.Popen(child)
            try:
                agent, transport, wall = _run_agent(args)
            finally:
                sim.wait(timeout=120)
            record = json.loads(out.read_text())
            published = {round(stamp, 6): t for stamp, t in record["frames"]}
            for timing in agent.timings:
                sent = published.get(round(timing["frame"], 6))
                if "command_wall" not in timing or sent is None:
                    continue
                kind = "planning" if timing.get("planning") else "driving"
                latency[kind].append(timing["command_wall"] - sent)
                decision[kind].append(timing["decision_s"])
            frame_transport += [rx - published[round(stamp, 6)] for stamp, rx in transport if round(stamp, 6) in published]
            metrics = record["metrics"] or {}
            episodes.append(
                {
                    "episode": episode,
                    "steps": metrics.get("num_steps"),
                    "success": metrics.get("success"),
                    "spl": metrics.get("spl"),
                    "agent_result": (agent.results or [{}])[0].get("status"),
                    "wall_s": round(wall, 1),
                }
            )
            agent.destroy()
        rclpy.try_shutdown()
    figures = {
        "resolution": list(args.resolution),
        "real_time_factor": args.real_time_factor,
        "episodes": episodes,
        "sensor_to_command": {k: _stats(v) for k, v in latency.items()},
        "decision": {k: _stats(v) for k, v in decision.items()},
        "frame_transport": _stats(frame_transport),
        "load_average": [round(load_before, 2), round(os.getloadavg()[0], 2)],
        "cores": os.cpu_count(),
    }
    print(
        f"{args.resolution[0]}x{args.resolution[1]}, real-time factor {args.real_time_factor}, "
        f"load average {figures['load_average'][0]} -> {figures['load_average'][1]} on {figures['cores']} cores:"
    )
    for e in episodes:
        print(f"  episode {e['episode']}: {e['steps']} steps, success {e['success']}, {e['agent_result']}, {e['wall_s']} s")
    for name in ("driving", "planning"):
        s, d = figures["sensor_to_command"][name], figures["decision"][name]
        print(
            f"  sensor message -> command, {name:<8}: n={s['n']:<3} median {s.get('median_ms')} ms, p90 {s.get('p90_ms')} ms "
            f"(decision alone: median {d.get('median_ms')} ms, p90 {d.get('p90_ms')} ms)"
        )
    t = figures["frame_transport"]
    print(f"  frame transport (sim publish -> subscriber): n={t['n']} median {t.get('median_ms')} ms, p90 {t.get('p90_ms')} ms")
    print(json.dumps(figures))
    return 0


def _run_agent(args: argparse.Namespace) -> tuple[Any, list[tuple[float, float]], float]:
    """The agent node (this process) until its episode's result; its timings, the frames' arrival times."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image

    from imaginenav.compose.options import RunOptions
    from imaginenav.ros.agent_node import RosAgentNode
    from imaginenav.ros.convert import stamp_seconds
    from imaginenav.ros.options import RosAgentOptions

    # The oracle's perception, as when the figures in docs/robot.md were measured.
    run = RunOptions(proposer="uniform", synthesizer="warp", panorama="turn", perception="oracle", max_steps=args.max_steps)
    agent = RosAgentNode(run, RosAgentOptions(category_topic="camera/category", write_run_folder=False), use_sim_time=True)
    transport: list[tuple[float, float]] = []
    lock = threading.Lock()

    def on_frame(msg: Any) -> None:
        with lock:
            transport.append((stamp_seconds(msg.header.stamp), time.time()))

    agent.node.create_subscription(Image, agent.options.rgb_topic, on_frame, qos_profile_sensor_data)
    executor = SingleThreadedExecutor()
    executor.add_node(agent.node)
    start = time.monotonic()
    while not agent.results and time.monotonic() - start < args.timeout:
        executor.spin_once(timeout_sec=0.05)
    wall = time.monotonic() - start
    for _ in range(40):  # the result and the zero twist go out
        executor.spin_once(timeout_sec=0.01)
    return agent, transport, wall


if __name__ == "__main__":
    sys.exit(main())
