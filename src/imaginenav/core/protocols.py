"""One small Protocol per pluggable part. Implementations live elsewhere."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from imaginenav.core.geometry import RelativePose
from imaginenav.core.types import Decision, View

__all__ = [
    "PoseRenderer",
    "WaypointProposer",
    "ViewSynthesizer",
    "Option",
    "Planner",
    "Detection",
    "TargetDetector",
    "PointGoalController",
    "Agent",
]


@runtime_checkable
class PoseRenderer(Protocol):
    """Renders what cameras at an arbitrary world pose see. Env adapters implement it."""

    def render_pose(
        self, position: Sequence[float], yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0
    ) -> list[View]:
        """One view per heading offset (radians CCW), cameras at camera height above ``position``."""
        ...


@runtime_checkable
class WaypointProposer(Protocol):
    """Proposes one relative pose per view, in the frame of that view's camera."""

    def propose(self, views: Sequence[View]) -> list[RelativePose]: ...


@runtime_checkable
class ViewSynthesizer(Protocol):
    """Imagines the view from a pose relative to a source view's camera."""

    has_semantics: bool
    """Whether imagined views carry a semantic channel (the semantic stand-in planner needs it)."""

    def imagine(self, view: View, pose: RelativePose) -> View: ...


@dataclass
class Option:
    """One choice offered to a planner: an (imagined or current) view and where it leads."""

    view: View
    pose: RelativePose
    """The waypoint in the agent's body frame (what the controller will drive to)."""
    label: str = ""


@runtime_checkable
class Planner(Protocol):
    """Picks the most promising option for finding ``target``."""

    def choose(self, target: str, options: Sequence[Option]) -> Decision: ...


@dataclass
class Detection:
    """A target detection in one view."""

    view_index: int
    pixel: tuple[int, int]
    """(u, v) column and row of the detection's centre."""
    mask: np.ndarray | None = None
    """(H, W) bool, where known."""
    score: float = 1.0


@runtime_checkable
class TargetDetector(Protocol):
    """Finds the target category in the current views."""

    def detect(self, target: str, views: Sequence[View]) -> list[Detection]: ...


@runtime_checkable
class PointGoalController(Protocol):
    """Drives to a sub-goal given in the agent's frame at reset, tracked by odometry after."""

    def reset(self, goal: RelativePose, obs: Mapping[str, Any] | None = None) -> None: ...

    def act(self, obs: Mapping[str, Any]) -> int | None:
        """The next action id, or None when the sub-goal is reached or given up."""
        ...


@runtime_checkable
class Agent(Protocol):
    """habitat-lab's ``habitat.Agent`` contract: ``reset()`` then ``act(observations)`` each step."""

    def reset(self) -> None: ...

    def act(self, observations: Mapping[str, Any]) -> int | dict[str, int]: ...
