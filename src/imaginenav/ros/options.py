"""The ROS nodes' options: dataclasses whose fields are the command line's flags
(:mod:`imaginenav.core.flags`) and the nodes' ROS parameters (:func:`declare_parameters`), so the
two cannot drift. A flag's value is the parameter's default; ``--ros-args -p name:=value`` (or a
parameter file) overrides it.

``imaginenav ros agent``: the agent's own options are :class:`~imaginenav.compose.options.RunOptions`
less :data:`AGENT_EXCLUDED` (what only a simulator run has), plus :class:`RosAgentOptions`.
``imaginenav ros sim``: :class:`RosSimOptions`. Both share :class:`RosTopics`. Imports no rclpy
(the parameter helpers are given the node).
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from dataclasses import dataclass
from typing import Any, TypeVar

from imaginenav.core.flags import field_docs
from imaginenav.ros.motion import MotionLimits

__all__ = [
    "RosTopics",
    "RosAgentOptions",
    "RosSimOptions",
    "AGENT_EXCLUDED",
    "camera_topics",
    "declare_parameters",
    "motion_limits",
]

T = TypeVar("T")

AGENT_EXCLUDED = ("dataset", "split", "env", "env_options", "resolution")
"""RunOptions fields the robot's agent has no use for: the robot is the env, its camera sets the resolution."""


@dataclass
class RosTopics:
    """Topic names (relative: a namespace or remapping moves them) shared by the agent and the sim."""

    rgb_topic: str = "camera/color/image_raw"
    """sensor_msgs/Image, rgb8 (bgr8, rgba8, bgra8, mono8 read too)."""
    depth_topic: str = "camera/depth/image_raw"
    """sensor_msgs/Image, 32FC1 metres or 16UC1 millimetres, registered to the colour camera."""
    camera_info_topic: str = "camera/color/camera_info"
    """sensor_msgs/CameraInfo of the colour camera (its K gives the intrinsics)."""
    rig_cameras: tuple[str, ...] = ()
    """With --panorama rig: the rig's camera namespaces, camera 0 (forward) first; camera NAME's topics
    are NAME/color/image_raw, NAME/depth/image_raw, NAME/color/camera_info (and NAME/category with a
    category topic). Empty: the one camera of rgb_topic, depth_topic, camera_info_topic."""
    rig_headings_deg: tuple[float, ...] = (0.0, 60.0, 120.0, 180.0, 240.0, 300.0)
    """Heading of each rig camera from the base's, degrees CCW (one per rig camera)."""
    category_topic: str = ""
    """sensor_msgs/Image 32SC1 of category ids (the sim's oracle labels, for the oracle-perception
    components); empty: none (a real robot)."""
    odom_topic: str = "odom"
    """nav_msgs/Odometry of the base (REP-103/105)."""
    cmd_vel_topic: str = "cmd_vel"
    """geometry_msgs/Twist to the base."""
    goal_topic: str = "imaginenav/goal"
    """std_msgs/String: a category ("toilet") or a sentence ("find a toilet")."""
    state_topic: str = "imaginenav/state"
    """std_msgs/String, JSON: the agent's state and why."""
    result_topic: str = "imaginenav/result"
    """std_msgs/String, JSON: how an episode ended (published on STOP, the step limit or an abort)."""
    metrics_topic: str = "imaginenav/episode_metrics"
    """std_msgs/String, JSON: the sim's habitat metrics of the episode, when the agent has ended it."""


@dataclass
class RosAgentOptions(RosTopics, MotionLimits):
    """``imaginenav ros agent``: the robot's body, the pairing, the safety limits, the watcher topics."""

    camera_height: float = 0.88
    """Camera height above the floor, m."""
    camera_pitch_deg: float = 0.0
    """Camera pitch, degrees, positive up."""
    min_depth: float = 0.5
    """Depth sensor's near limit, m."""
    max_depth: float = 5.0
    """Depth sensor's far limit, m."""
    forward_step: float = 0.25
    """Length of one move_forward, m (habitat's)."""
    turn_angle_deg: float = 30.0
    """Angle of one turn, degrees (habitat's)."""
    pair_tolerance: float = 0.05
    """RGB and depth whose stamps differ by at most this many seconds are one frame."""
    settle_time: float = 0.1
    """After a motion, the frame and odometry the agent reads are stamped at least this long after the stop, s."""
    sensor_timeout: float = 1.0
    """No command while the camera or the odometry has been silent longer than this, s (the base is stopped, the state says why)."""
    decision_timeout: float = 120.0
    """A decision (a planning cycle, a VLM call) taking longer than this, wall seconds, ends the episode (zero velocity, state and result say why); above the VLM client's call deadline (90 s), so that its fallback acts first."""
    max_jump_distance: float = 0.5
    """Consecutive odometry messages farther apart than this are a jump: the episode stops, m."""
    max_jump_angle_deg: float = 45.0
    """Consecutive odometry headings farther apart than this are a jump, degrees."""
    control_rate: float = 20.0
    """Control loop rate, Hz of the node's clock (simulated under use_sim_time)."""
    frame_id: str = "odom"
    """Frame of the published path (the odometry's)."""
    out: str | None = None
    """Run folder of each episode (None: runs/<run name>); written when an episode ends."""
    write_run_folder: bool = True
    """Write the run folder (HTML, pictures) when an episode ends."""
    options_image_topic: str = "imaginenav/options_image"
    """sensor_msgs/Image: each cycle's stitched options, the chosen one framed."""
    reason_topic: str = "imaginenav/reason"
    """std_msgs/String: each cycle's choice and the planner's reason."""
    path_topic: str = "imaginenav/path"
    """nav_msgs/Path: the poses of the episode so far."""


@dataclass
class RosSimOptions(RosTopics):
    """``imaginenav ros sim``: the built-in world as a robot."""

    dataset: str = "data/builtin"
    """Built-in dataset folder (imaginenav world make)."""
    split: str = "val"
    """Dataset split."""
    episode: str | None = None
    """Episode id (None: the split's first)."""
    goal: str | None = None
    """Any category the house has instead of the episode's (open vocabulary)."""
    resolution: tuple[int, int] = (256, 256)
    """Camera width and height, pixels."""
    max_steps: int | None = None
    """Episode step limit (None: 500, habitat's)."""
    depth_encoding: str = "32FC1"
    """Depth image encoding: 32FC1 (metres) or 16UC1 (millimetres)."""
    publish_goal: bool = True
    """Publish the episode's goal on goal_topic (until the agent's state shows it was taken)."""
    real_time_factor: float = 1.0
    """Simulated seconds per wall second (the /clock it publishes runs this fast)."""
    tick: float = 0.02
    """Simulated seconds per simulation tick (the twist is integrated at this step)."""
    camera_rate: float = 10.0
    """Camera frames per simulated second."""
    odom_rate: float = 50.0
    """Odometry messages per simulated second."""
    cmd_timeout: float = 0.3
    """A twist older than this (simulated seconds) counts as zero: the motion ends and is snapped. Keep
    it times the agent's speeds under half a step (0.3 s × 0.25 m/s, × 0.8 rad/s: 0.075 m, 14°), so that
    a late zero twist cannot add a step."""
    exit_after_episode: bool = False
    """Exit once the episode's metrics are published."""


def camera_topics(topics: RosTopics) -> list[tuple[str, str, str, str]]:
    """``(rgb, depth, camera_info, category or "")`` topics of each camera, camera 0 first."""
    if not topics.rig_cameras:
        return [(topics.rgb_topic, topics.depth_topic, topics.camera_info_topic, topics.category_topic)]
    return [
        (
            f"{n}/color/image_raw",
            f"{n}/depth/image_raw",
            f"{n}/color/camera_info",
            f"{n}/category" if topics.category_topic else "",
        )
        for n in topics.rig_cameras
    ]


def motion_limits(options: MotionLimits) -> MotionLimits:
    """The :class:`MotionLimits` part of ``options``."""
    return MotionLimits(**{f.name: getattr(options, f.name) for f in dataclasses.fields(MotionLimits)})


def _coerce(tp: Any, value: Any) -> Any:
    """A parameter's value as field type ``tp`` (ROS parameters are typed loosely: 1 for 1.0)."""
    origin = typing.get_origin(tp)
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if value is None:
        return None
    if origin in (typing.Union, types.UnionType) and len(args) == 1:
        if value == "" and args[0] is not str:
            return None
        return _coerce(args[0], value)
    if tp is bool:
        return value if isinstance(value, bool) else str(value).lower() in ("1", "true", "yes", "on")
    if tp in (int, float, str):
        return tp(value)
    if origin is typing.Literal:
        return value
    if origin is tuple or tp is tuple:
        element = args[0] if args else str
        if isinstance(value, str):  # an empty tuple travels as "" (ROS has no empty array of unknown type)
            return tuple(element(v) for v in value.split(",") if v.strip())
        return tuple(element(v) for v in value)
    if origin is dict or tp is dict:
        return json.loads(value) if isinstance(value, str) else dict(value)
    return value


def _parameter_value(value: Any) -> Any:
    """A field's value as a ROS parameter's (dicts as JSON text, tuples as lists)."""
    if isinstance(value, dict):
        return json.dumps(value, sort_keys=True)
    if isinstance(value, tuple):
        return list(value) if value else ""
    return value


def declare_parameters(node: Any, options: T, *, exclude: tuple[str, ...] = (), extra: dict[str, Any] | None = None) -> T:
    """Declare a ROS parameter per field of dataclass ``options`` (less ``exclude``), its value
    the default and its attribute docstring the description, and return ``options`` with the
    parameters' values (a ``--ros-args -p`` override or a parameter file wins). ``extra``: more
    name -> (value) parameters, returned in ``extra`` in place."""
    from rcl_interfaces.msg import ParameterDescriptor

    cls = type(options)
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name in exclude:
            continue
        descriptor = ParameterDescriptor(description=docs.get(f.name, ""), dynamic_typing=True)
        value = node.declare_parameter(f.name, _parameter_value(getattr(options, f.name)), descriptor).value
        changes[f.name] = _coerce(hints.get(f.name, str), value)
    for name, value in (extra or {}).items():
        descriptor = ParameterDescriptor(description=f"{name} (JSON)", dynamic_typing=True)
        got = node.declare_parameter(name, _parameter_value(value), descriptor).value
        extra[name] = json.loads(got) if isinstance(value, dict) and isinstance(got, str) else got  # type: ignore[index]
    return dataclasses.replace(options, **changes)  # type: ignore[type-var]
