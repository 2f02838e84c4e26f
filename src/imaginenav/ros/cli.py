"""``imaginenav ros agent`` and ``imaginenav ros sim``: their flags, generated from the options
dataclasses (the same fields are the nodes' ROS parameters: a flag sets the default,
``-- --ros-args -p name:=value`` overrides it).

Examples::

    imaginenav ros sim --dataset data/demo --real-time-factor 1
    imaginenav ros agent --planner vlm --vlm-base-url http://127.0.0.1:8000/v1 --vlm-model llava
    imaginenav ros agent -- --ros-args -p use_sim_time:=true -p max_linear_speed:=0.3
"""

from __future__ import annotations

import argparse

from imaginenav.core.flags import add_config_argument, add_dataclass_arguments, dataclass_from_args

__all__ = ["add_ros_parser"]


def _ros_args(args: argparse.Namespace) -> list[str]:
    extra = list(getattr(args, "ros_args", None) or [])
    return extra[1:] if extra[:1] == ["--ros-args"] else extra


def _cmd_agent(args: argparse.Namespace) -> int:
    from imaginenav.compose.options import run_options_from_args
    from imaginenav.ros.agent_node import run_agent_node
    from imaginenav.ros.options import RosAgentOptions

    return run_agent_node(run_options_from_args(args), dataclass_from_args(RosAgentOptions, args), _ros_args(args))


def _cmd_sim(args: argparse.Namespace) -> int:
    from imaginenav.ros.options import RosSimOptions
    from imaginenav.ros.sim_node import run_sim_node

    return run_sim_node(dataclass_from_args(RosSimOptions, args), _ros_args(args))


def add_ros_parser(sub: argparse._SubParsersAction) -> None:
    """The ``ros`` command group (its modules import rclpy only when a command runs)."""
    from imaginenav.compose.options import RunOptions, add_run_arguments, components_epilog
    from imaginenav.ros.options import AGENT_EXCLUDED, RosAgentOptions, RosSimOptions

    ros = sub.add_parser("ros", help="ImagineNav on a robot: ROS 2 nodes (pip install imaginenav[ros]; docs/robot.md)")
    rsub = ros.add_subparsers(dest="ros_command", required=True)
    tail = "ROS arguments after --: imaginenav ros %s [flags] -- --ros-args -p name:=value (every flag is a parameter)"
    agent = rsub.add_parser(
        "agent",
        help="the ImagineNav agent on a robot's topics (one camera, turning)",
        description=__doc__,
        epilog=f"{tail % 'agent'}\n\n{components_epilog()}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_argument(agent)
    add_run_arguments(agent, exclude=AGENT_EXCLUDED, defaults=RunOptions(panorama="turn"))
    add_dataclass_arguments(agent, RosAgentOptions)
    agent.add_argument("ros_args", nargs="*", help="after --: ROS arguments (--ros-args -p name:=value ...)")
    agent.set_defaults(func=_cmd_agent)
    sim = rsub.add_parser(
        "sim",
        help="the built-in world as a ROS 2 robot, on /clock's simulated time",
        description=__doc__,
        epilog=tail % "sim",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_argument(sim)
    add_dataclass_arguments(sim, RosSimOptions)
    sim.add_argument("ros_args", nargs="*", help="after --: ROS arguments (--ros-args -p name:=value ...)")
    sim.set_defaults(func=_cmd_sim)
