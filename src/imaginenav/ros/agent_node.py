"""``imaginenav ros agent``: the ImagineNav agent as an rclpy node on a robot's topics.

The node is the env of a habitat ``Agent``: each step it builds the observation of the contract
(:mod:`imaginenav.core.observations`) from the newest RGB-D pair, the camera's intrinsics and the
odometry (gps and compass from the pose at which the goal arrived), calls ``agent.act`` in a worker
thread (the executor keeps spinning: odometry, safety), and executes the action it returns as an
odometry-checked motion (:class:`~imaginenav.ros.motion.Motion`), then waits until the motion has
settled and a frame stamped after it has arrived. STOP publishes zero velocity and the result.

Safety: no command while the camera or the odometry is older than ``sensor_timeout`` (the base is
stopped, the state says why, the motion resumes when the data come back); an odometry jump, a
decision slower than ``decision_timeout`` (a VLM that does not answer) or an error in the agent end
the episode with zero velocity and a result that says why; never a crash. ctrl-C stops the base.

Every topic, QoS and parameter is in docs/robot.md.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import json
import logging
import math
import re
import signal
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.compose.options import RunOptions
from imaginenav.core.types import Action
from imaginenav.ros import require_rclpy
from imaginenav.ros.convert import (
    ImageFormatError,
    PlanarPose,
    StampPairer,
    gps_compass_from_odometry,
    image_to_depth,
    image_to_labels,
    image_to_rgb,
    intrinsics_from_camera_info,
    planar_pose_from_odometry,
    rep103_quaternion_from_yaw,
    resize_nearest,
    rgb_message,
    stamp_parts,
    stamp_seconds,
)
from imaginenav.ros.motion import Motion, odometry_jump, stale_reason
from imaginenav.ros.options import AGENT_EXCLUDED, RosAgentOptions, camera_topics, declare_parameters, motion_limits

logger = logging.getLogger(__name__)

__all__ = ["RosAgentNode", "goal_category", "run_agent_node"]

_GOAL_WORDS = re.compile(r"^(please\s+)?((find|go\s+to|look\s+for|search\s+for|navigate\s+to)\s+)?((a|an|the|some)\s+)?")


def goal_category(text: str, categories: Any = ()) -> str:
    """The category a goal message names: ``"toilet"`` or ``"find a toilet"`` -> ``toilet``;
    ``"find the tv monitor"`` -> ``tv_monitor`` when the table has it (open vocabulary otherwise)."""
    name = _GOAL_WORDS.sub("", " ".join(str(text).strip().lower().split())).strip(" .!?")
    underscored = name.replace(" ", "_")
    return underscored if underscored in categories else name


def _oracle_label_readers(config: Any) -> list[str]:
    """The components of ``config`` that read the ground-truth category channel (the oracle perception)."""
    from imaginenav.core.perception import DEFAULT_PERCEPTION, PERCEPTION_DETECTOR, PERCEPTION_PLANNER_SEMANTICS

    readers = []
    if config.detector is not None and config.detector.name == PERCEPTION_DETECTOR["oracle"]:
        readers.append(f"--detector {config.detector.name}")
    if config.planner is not None and config.planner.name == "semantic":
        semantics = config.planner.options.get("semantics", PERCEPTION_PLANNER_SEMANTICS[DEFAULT_PERCEPTION])
        if semantics == PERCEPTION_PLANNER_SEMANTICS["oracle"]:
            readers.append(f"--planner semantic (semantics={semantics})")
    return readers


class RosAgentNode:
    """The agent node (see the module docstring). ``context``: an rclpy context (tests run two
    nodes in one process, each on its own DDS participant); ``use_sim_time``: read ``/clock``."""

    def __init__(
        self,
        run_options: RunOptions,
        options: RosAgentOptions,
        *,
        context: Any = None,
        use_sim_time: bool = False,
        ros_args: list[str] | None = None,
        node_name: str = "imaginenav_agent",
    ) -> None:
        require_rclpy()
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from nav_msgs.msg import Path as PathMsg
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import CameraInfo, Image
        from std_msgs.msg import String

        overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] if use_sim_time else []
        cli_args = ["--ros-args", *ros_args] if ros_args else None
        self.node = Node(node_name, context=context, parameter_overrides=overrides, cli_args=cli_args)
        self.run_options = declare_parameters(self.node, run_options, exclude=AGENT_EXCLUDED)
        self.options = declare_parameters(self.node, options)
        self._check_options()
        self.limits = motion_limits(self.options)
        self._Twist, self._String, self._PathMsg = Twist, String, PathMsg
        o = self.options
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        n = self.node
        self.cameras = camera_topics(o)
        """Each camera's (rgb, depth, camera_info, category) topics, camera 0 first."""
        self.pairers = [StampPairer(o.pair_tolerance) for _ in self.cameras]
        self._categories: list[deque[tuple[float, Any]]] = [deque(maxlen=8) for _ in self.cameras]
        self._camera_infos: list[Any] = [None for _ in self.cameras]
        self._frame_rxs: list[float | None] = [None for _ in self.cameras]
        for k, (rgb_topic, depth_topic, info_topic, category_topic) in enumerate(self.cameras):
            n.create_subscription(Image, rgb_topic, functools.partial(self._on_rgb, k), qos_profile_sensor_data)
            n.create_subscription(Image, depth_topic, functools.partial(self._on_depth, k), qos_profile_sensor_data)
            n.create_subscription(CameraInfo, info_topic, functools.partial(self._on_camera_info, k), qos_profile_sensor_data)
            if category_topic:
                n.create_subscription(Image, category_topic, functools.partial(self._on_category, k), qos_profile_sensor_data)
        n.create_subscription(Odometry, o.odom_topic, self._on_odom, qos_profile_sensor_data)
        n.create_subscription(String, o.goal_topic, self._on_goal, reliable)
        self.cmd_pub = n.create_publisher(Twist, o.cmd_vel_topic, reliable)
        # Transient local: `ros2 topic echo` started late still gets the current state.
        self.state_pub = n.create_publisher(
            String,
            o.state_topic,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL),
        )
        self.result_pub = n.create_publisher(String, o.result_topic, latched)
        self.reason_pub = n.create_publisher(String, o.reason_topic, reliable)
        self.options_image_pub = n.create_publisher(Image, o.options_image_topic, latched)
        self.path_pub = n.create_publisher(PathMsg, o.path_topic, latched)
        self._odom: PlanarPose | None = None
        self._odom_stamp: float | None = None
        self._odom_rx: float | None = None
        self._jump: str | None = None
        self._worker = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="imaginenav-agent")
        self._goal: str | None = None
        self._goal_text: str | None = None
        self._phase = "idle"
        self._last_state: dict[str, Any] = {}
        self.results: list[dict[str, Any]] = []
        """Every result published (tests and the benchmark read them)."""
        self.timings: list[dict[str, float]] = []
        """Per action: the stamp of the frame it read, when it arrived and when the first command went
        out (node clock; ``command_wall``: wall clock), the decision's wall seconds, whether it ran a
        planning cycle."""
        self._episode_index = 0
        n.create_timer(1.0 / max(o.control_rate, 1e-3), self._tick)
        # The worker triggers it when a decision is done: the executor's thread acts on it at once.
        self._decided = n.create_guard_condition(self._tick)
        self._publish_state("idle", why="waiting for a goal on " + o.goal_topic)

    # ------------------------------------------------------------------ options
    def _check_options(self) -> None:
        from imaginenav.compose.build import check_options
        from imaginenav.compose.options import check_flags_used
        from imaginenav.core.errors import OptionError

        o = self.options
        if self.run_options.panorama == "rig":
            if len(o.rig_cameras) < 2 or len(o.rig_cameras) != len(o.rig_headings_deg):
                raise OptionError(
                    f"--panorama rig needs --rig-cameras NAME ... (two or more, forward first) and one "
                    f"--rig-headings-deg each; got {len(o.rig_cameras)} cameras, {len(o.rig_headings_deg)} headings"
                )
        elif o.rig_cameras:
            raise OptionError("--rig-cameras goes with --panorama rig (one camera: --panorama turn, its own topics)")
        check_flags_used(self.run_options)
        self.config = self.run_options.run_config()
        check_options(self.config)
        if not self.options.category_topic:
            oracle = _oracle_label_readers(self.config)
            if oracle:
                raise OptionError(
                    f"{' and '.join(oracle)} read the oracle's category labels, which only the sim publishes: give "
                    "--category-topic (the sim's: camera/category), or perception a robot has (--detector learned "
                    "--planner-opt semantics=learned, or the vlm components)"
                )

    def now(self) -> float:
        """The node clock in seconds (simulated time under use_sim_time)."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ subscriptions
    def _on_rgb(self, k: int, msg: Any) -> None:
        self.pairers[k].add_rgb(msg)
        self._frame_rxs[k] = self.now()
        self._on_frame()

    def _on_depth(self, k: int, msg: Any) -> None:
        self.pairers[k].add_depth(msg)
        self._on_frame()

    def _on_frame(self) -> None:
        """A frame that may complete a pair: decide now rather than at the next control tick."""
        if self._phase == "waiting":
            self._tick()

    def _on_category(self, k: int, msg: Any) -> None:
        self._categories[k].append((stamp_seconds(msg.header.stamp), msg))
        self._on_frame()

    def _on_camera_info(self, k: int, msg: Any) -> None:
        self._camera_infos[k] = msg

    def _on_odom(self, msg: Any) -> None:
        pose = planar_pose_from_odometry(msg)
        if self._odom is not None and self._goal is not None and self._jump is None:
            self._jump = odometry_jump(self._odom, pose, self.options.max_jump_distance, self.options.max_jump_angle_deg)
        self._odom, self._odom_stamp, self._odom_rx = pose, stamp_seconds(msg.header.stamp), self.now()

    def _on_goal(self, msg: Any) -> None:
        from imaginenav.world.categories import CATEGORIES

        text = str(msg.data).strip()
        if not text:
            return
        if self._goal is not None and text == self._goal_text:
            return  # the same goal again (a publisher repeating it) while it runs
        if self._goal is not None:
            self._finish("aborted", f"a new goal arrived: {text!r}")
        self._goal_text = text
        self._goal = goal_category(text, CATEGORIES)
        self._episode_index += 1
        self._agent: Any = None
        self._steps = 0
        self._start: PlanarPose | None = None
        self._path: list[PlanarPose] = []
        self._motion: Motion | None = None
        self._ready_after = self.now()
        self._future: concurrent.futures.Future | None = None
        self._halted: str | None = None
        self._jump = None
        self._published_cycles = 0
        self._phase = "waiting"
        logger.info("goal %r: find %s", text, self._goal)
        self._publish_state("waiting", why="goal received: waiting for the first frame")

    # ------------------------------------------------------------------ publishing
    def _publish_state(self, state: str, **data: Any) -> None:
        message = {"state": state, "goal": self._goal, "step": getattr(self, "_steps", 0), **data}
        if message != self._last_state:
            self._last_state = message
            self.state_pub.publish(self._String(data=json.dumps(message)))
            log = logger.warning if state in ("halted", "aborted") else logger.info
            log("state: %s", json.dumps(message))

    def stop_base(self) -> None:
        """Publish zero velocity."""
        self.cmd_pub.publish(self._Twist())

    def _command(self, linear: float, angular: float) -> None:
        twist = self._Twist()
        twist.linear.x, twist.angular.z = float(linear), float(angular)
        self.cmd_pub.publish(twist)

    def _publish_path(self) -> None:
        from geometry_msgs.msg import PoseStamped

        path = self._PathMsg()
        path.header.frame_id = self.options.frame_id
        path.header.stamp.sec, path.header.stamp.nanosec = stamp_parts(self.now())
        for pose in self._path:
            ps = PoseStamped()
            ps.header = path.header
            ps.pose.position.x, ps.pose.position.y = pose.x, pose.y
            q = rep103_quaternion_from_yaw(pose.yaw)
            ps.pose.orientation.x, ps.pose.orientation.y, ps.pose.orientation.z, ps.pose.orientation.w = q
            path.poses.append(ps)
        self.path_pub.publish(path)

    def _publish_cycles(self) -> None:
        """The stitched options and the reason of every planning cycle not yet published."""
        from imaginenav.runs.episode_report import cycle_picture

        history = list(getattr(self._agent, "history", ()))
        for record in history[self._published_cycles :]:
            if not record.decision:
                break  # decided on a later step
            self._published_cycles += 1
            choice = record.decision.get("choice")
            self.reason_pub.publish(
                self._String(
                    data=json.dumps(
                        {
                            "cycle": record.index,
                            "step": record.step,
                            "choice": None if choice is None else int(choice) + 1,
                            "reason": str(record.decision.get("reason", "")),
                        }
                    )
                )
            )
            if record.imagined:
                self.options_image_pub.publish(rgb_message(cycle_picture(record), self.now(), "imaginenav_options"))

    # ------------------------------------------------------------------ the control loop
    def _tick(self) -> None:
        try:
            self._step_loop()
        except Exception as exc:  # never a crash: zero velocity and a result that says why
            logger.exception("agent node error")
            if self._goal is not None:
                self._finish("aborted", f"error: {type(exc).__name__}: {exc}")
            else:
                self.stop_base()

    def _step_loop(self) -> None:
        if self._goal is None:
            return
        o, now = self.options, self.now()
        if self._jump is not None:
            self._finish("aborted", self._jump)
            return
        stale = stale_reason(now, {**self._camera_names(self._frame_rxs), "odometry": self._odom_rx}, o.sensor_timeout)
        if self._phase == "moving":
            if stale is not None:
                self._halt(stale)
                return
            if self._halted is not None:
                self._resume()
            assert self._motion is not None and self._odom is not None
            linear, angular = self._motion.command(self._odom, now)
            if self._motion.status == "running":
                self._command(linear, angular)
                if self.timings and "command" not in self.timings[-1]:
                    self.timings[-1].update(command=now, command_wall=time.time())
                return
            self.stop_base()
            self._end_motion(now)
        elif self._phase == "waiting":
            if stale is not None:
                self._halt(stale)
                return
            if self._halted is not None:
                self._resume()
            self._maybe_decide(now)
        elif self._phase == "thinking":
            self._collect(now)

    def _halt(self, why: str) -> None:
        """Stop the base and say why, once per halt (the motion under way resumes after it)."""
        if self._halted is None:
            self.stop_base()
            self._halted = why
            self._publish_state("halted", why=why)

    def _resume(self) -> None:
        why, self._halted = self._halted, None
        if self._phase == "moving" and self._motion is not None:
            # Restart the motion from where it is: a fresh profile and deadline.
            m = self._motion
            self._motion = Motion(
                m.action, m.start, self.now(), self.limits, self.options.forward_step, self.options.turn_angle_deg
            )
        self._publish_state(self._phase, why=f"resumed after: {why}")

    def _end_motion(self, now: float) -> None:
        motion = self._motion
        assert motion is not None and self._odom is not None
        self._path.append(self._odom)
        self._publish_path()
        status = motion.status
        self._motion = None
        self._ready_after = now + self.options.settle_time
        self._phase = "waiting"
        self._publish_state(
            "waiting", why=f"{motion.action.name.lower()} {status}", progress=round(motion.progress(self._odom), 4)
        )

    def _camera_names(self, values: list[Any]) -> dict[str, Any]:
        """``values`` (one per camera) by the cameras' names in messages: "camera", or "camera NAME" in a rig."""
        if not self.options.rig_cameras:
            return {"camera": values[0]}
        return {f"camera {name}": value for name, value in zip(self.options.rig_cameras, values)}

    def _frame(self, after: float) -> tuple[float, list[tuple[Any, Any, Any]]] | None:
        """Camera 0's stamp and each camera's newest (rgb, depth, category) stamped at or after ``after``, or None."""
        frames = []
        for k, (_, _, _, category_topic) in enumerate(self.cameras):
            pair = self.pairers[k].newest()
            if pair is None or pair[0] < after:
                return None
            category = None
            if category_topic:
                tolerance = self.options.pair_tolerance
                near = [(abs(t - pair[0]), m) for t, m in self._categories[k] if abs(t - pair[0]) <= tolerance]
                if not near:
                    return None
                category = min(near, key=lambda item: item[0])[1]
            frames.append((pair, category))
        return frames[0][0][0], [(pair[1], pair[2], category) for pair, category in frames]

    def _maybe_decide(self, now: float) -> None:
        max_steps = self.config.sim.max_steps
        if self._steps >= max_steps:
            self._finish("step_limit", f"{self._steps} steps taken (limit {max_steps})")
            return
        missing = [topics[2] for topics, info in zip(self.cameras, self._camera_infos) if info is None]
        if missing:
            self._publish_state("waiting", why="no camera_info yet on " + ", ".join(missing))
            return
        frame = self._frame(self._ready_after)
        if frame is None or self._odom_stamp is None or self._odom_stamp < self._ready_after:
            self._publish_state("waiting", why="waiting for a frame and odometry after the last motion")
            return
        stamp, messages = frame
        assert self._odom is not None  # its stamp was checked above
        if self._start is None:
            self._start = self._odom
            self._path = [self._odom]
        obs = self._observation(messages)
        self._phase = "thinking"
        self._think_start = time.monotonic()
        cycles = len(getattr(self._agent, "history", ()))
        self.timings.append({"frame": stamp, "frame_rx": now, "cycles_before": cycles})
        self._future = self._worker.submit(self._act, obs)
        self._future.add_done_callback(lambda _: self._decided.trigger())
        self._publish_state("thinking", why="deciding the next action")

    def _observation(self, messages: list[tuple[Any, Any, Any]]) -> dict[str, Any]:
        """The observation contract's dict: each camera's rgb, depth (and category), gps, compass, the goal."""
        from imaginenav.core.observations import camera_key
        from imaginenav.world.categories import CATEGORIES

        o = self.options
        assert self._start is not None and self._odom is not None
        gps, compass = gps_compass_from_odometry(self._start, self._odom)
        obs: dict[str, Any] = {
            "gps": gps.astype(np.float32),
            "compass": np.array([compass], dtype=np.float32),
            "objectgoal": np.array([CATEGORIES.get(str(self._goal), 0)], dtype=np.int64),
        }
        for k, (rgb_msg, depth_msg, category_msg) in enumerate(messages):
            rgb = image_to_rgb(rgb_msg)
            height, width = rgb.shape[:2]
            info = (int(self._camera_infos[k].width), int(self._camera_infos[k].height))
            if info != (width, height):
                raise ImageFormatError(f"camera_info is for {info[0]}x{info[1]} images, the colour images are {width}x{height}")
            depth = resize_nearest(image_to_depth(depth_msg, o.min_depth, o.max_depth), height, width)
            obs[camera_key("rgb", k)] = rgb
            obs[camera_key("depth", k)] = depth[..., None]
            if category_msg is not None:
                obs[camera_key("category", k)] = resize_nearest(image_to_labels(category_msg), height, width)[..., None]
        return obs

    def _camera_spec(self) -> Any:
        from imaginenav.core.observations import CameraSpec

        o = self.options
        intrinsics = [intrinsics_from_camera_info(info) for info in self._camera_infos]
        if any(i != intrinsics[0] for i in intrinsics):
            raise ImageFormatError(
                f"the rig's cameras differ in their intrinsics ({intrinsics}); the agent takes one camera model"
            )
        headings = tuple(math.radians(h) for h in o.rig_headings_deg) if o.rig_cameras else (0.0,)
        return CameraSpec(
            intrinsics=intrinsics[0],
            camera_height=o.camera_height,
            min_depth=o.min_depth,
            max_depth=o.max_depth,
            rig_headings=headings,
            pitch=math.radians(o.camera_pitch_deg),
        )

    def _build_agent(self) -> Any:
        """The configured agent for this goal, built through the project's composition (a robot's context, no env)."""
        from imaginenav.compose.build import build_agent_in, seed_everything
        from imaginenav.core.build import BuildContext
        from imaginenav.world.categories import CATEGORIES

        config = self.config
        config = dataclasses.replace(config, agent=dataclasses.replace(config.agent, record_images=self.options.write_run_folder))
        seed_everything(config.seed)
        ctx = BuildContext(
            camera_spec=self._camera_spec(),
            category_table=dict(CATEGORIES),
            seed=config.seed,
            env=None,
            turn_angle_deg=self.options.turn_angle_deg,
        )
        agent = build_agent_in(config, ctx, target_name=self._goal)
        agent.reset()
        return agent

    def _act(self, obs: dict[str, Any]) -> int:
        if self._agent is None:
            self._agent = self._build_agent()
        return int(self._agent.act(obs))

    def _collect(self, now: float) -> None:
        future = self._future
        assert future is not None
        if not future.done():
            waited = time.monotonic() - self._think_start
            if waited > self.options.decision_timeout:
                self._finish("aborted", f"the decision took longer than {self.options.decision_timeout:.1f} s (decision_timeout)")
            return
        self._future = None
        self.timings[-1]["decision_s"] = time.monotonic() - self._think_start
        try:
            action = Action(future.result())
        except Exception as exc:  # the agent's error ends the episode, not the node
            logger.exception("the agent failed")
            self._finish("aborted", f"agent error: {type(exc).__name__}: {exc}")
            return
        self._steps += 1
        timing = self.timings[-1]
        timing.update(action=int(action), planning=len(getattr(self._agent, "history", ())) > timing["cycles_before"])
        self._publish_cycles()
        if action == Action.STOP:
            timing.update(command=now, command_wall=time.time())
            self._finish("stopped", "the agent called STOP")
            return
        if action in (Action.LOOK_UP, Action.LOOK_DOWN):
            # A fixed camera: the step counts, the view does not change.
            self._ready_after = now
            self._phase = "waiting"
            self._publish_state("waiting", why=f"{action.name.lower()}: the camera does not tilt (a step, no motion)")
            return
        assert self._odom is not None
        self._motion = Motion(action, self._odom, now, self.limits, self.options.forward_step, self.options.turn_angle_deg)
        self._phase = "moving"
        self._publish_state("moving", action=action.name.lower())
        self._step_loop()  # the first command now, not a tick later

    def _path_length(self) -> float:
        return float(sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in zip(self._path, self._path[1:])))

    def _finish(self, status: str, why: str) -> None:
        """End the episode: zero velocity, the result, the run folder."""
        self.stop_base()
        deciding = self._future is not None and not self._future.done()
        if self._future is not None:
            self._future.cancel()  # a decision still running is left to finish; its action is dropped
            self._future = None
        result = {
            "status": status,
            "why": why,
            "goal": self._goal,
            "goal_text": self._goal_text,
            "steps": self._steps,
            "path_length": round(self._path_length(), 4),
        }
        if self.options.write_run_folder and self._agent is not None and not deciding:
            try:
                result["folder"] = str(self._write_folder(result))
            except Exception as exc:  # a picture never fails a run
                logger.warning("could not write the run folder: %s", exc)
        self.results.append(result)
        self.result_pub.publish(self._String(data=json.dumps(result)))
        self._publish_state("aborted" if status == "aborted" else "done", why=why)
        logger.info("result: %s", json.dumps(result))
        self._goal = None
        self._phase = "idle"

    def _write_folder(self, result: dict[str, Any]) -> Path:
        from imaginenav.compose.episode import agent_records, checkpoint_hashes, prompt_hashes
        from imaginenav.core.provenance import git_revision
        from imaginenav.runs.episode_report import write_episode_folder

        config = self.config
        episode_id = f"ros{self._episode_index}"
        folder = Path(self.options.out) if self.options.out else Path(config.runs_dir) / config.run_name(episode_id)
        history, events = agent_records(self._agent)
        metrics = {
            "episode_id": episode_id,
            "object_category": self._goal,
            "num_steps": self._steps,
            "path_length": result["path_length"],
            "status": result["status"],
            "why": result["why"],
        }
        record = {
            "config": config.to_dict(),
            "ros": dataclasses.asdict(self.options),
            "seeds": {"run": config.seed},
            "git_revision": git_revision(),
            "checkpoints": checkpoint_hashes(self._agent),
            "prompts": prompt_hashes(self._agent),
            "episode_id": episode_id,
        }
        return write_episode_folder(
            folder, metrics=metrics, history=history, events=events, env=None, run_record=record, target=str(self._goal)
        )

    @property
    def phase(self) -> str:
        """idle, waiting, thinking or moving."""
        return self._phase

    @property
    def halted(self) -> str | None:
        """Why the base is held (stale data), or None."""
        return self._halted

    def destroy(self) -> None:
        """Stop the base, then the worker and the node."""
        try:
            self.stop_base()
        finally:
            self._worker.shutdown(wait=False, cancel_futures=True)
            self.node.destroy_node()


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def run_agent_node(run_options: RunOptions, options: RosAgentOptions, ros_args: list[str]) -> int:
    """``imaginenav ros agent``: spin the node until ctrl-C, then stop the base."""
    rclpy = require_rclpy()
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    # Our own ctrl-C handling: rclpy's would shut the context down before the base is stopped.
    rclpy.init(args=["imaginenav", "--ros-args", *ros_args] if ros_args else None, signal_handler_options=SignalHandlerOptions.NO)
    node = RosAgentNode(run_options, options)
    signal.signal(signal.SIGTERM, _interrupt)  # a launcher's or a container's stop: the base is stopped too
    executor = SingleThreadedExecutor()
    executor.add_node(node.node)
    try:
        while rclpy.ok(context=node.node.context):
            # A bounded wait: under use_sim_time with no /clock (the sim gone) nothing else wakes the
            # executor, and Python handles ctrl-C only between waits.
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        logger.info("ctrl-C (or SIGTERM): stopping the base")
    finally:
        node.stop_base()
        executor.spin_once(timeout_sec=0.1)  # let the zero twist go out
        node.destroy()
        rclpy.try_shutdown()
    return 0
