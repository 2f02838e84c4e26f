"""Plain data passed between components: camera intrinsics, views, actions, decisions, cycle records."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

__all__ = ["Action", "Intrinsics", "View", "Decision", "CycleRecord", "ACTION_NAMES"]


class Action(enum.IntEnum):
    """Habitat's ObjectNav discrete actions, with habitat-lab's ids."""

    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3
    LOOK_UP = 4
    LOOK_DOWN = 5


ACTION_NAMES = {a: a.name.lower() for a in Action}


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a camera, pixels. Square pixels, as habitat-sim's cameras."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @staticmethod
    def from_hfov(width: int, height: int, hfov_deg: float) -> Intrinsics:
        """Intrinsics of a camera with horizontal field of view ``hfov_deg`` (degrees)."""
        fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return Intrinsics(width, height, fx, fx, width / 2.0, height / 2.0)

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.width / (2.0 * self.fx)))

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.height / (2.0 * self.fy)))

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict[str, float]:
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
        }


@dataclass
class View:
    """One camera's observation.

    Pixel ``(u, v)`` has its centre at ``(u + 0.5, v + 0.5)``; ``v`` grows downward (image rows).
    Depth is the distance along the camera's viewing axis (z-depth, as habitat's depth sensor),
    in metres, clipped to the sensor's range.
    """

    rgb: np.ndarray
    """(H, W, 3) uint8."""
    depth: np.ndarray
    """(H, W) float32 metres."""
    intrinsics: Intrinsics
    camera_to_world: np.ndarray
    """4x4 camera-to-world matrix (OpenGL camera axes: looks down -z, +y up)."""
    semantic: np.ndarray | None = None
    """(H, W) int32 object instance ids; 0 where no object (walls, floor)."""
    category: np.ndarray | None = None
    """(H, W) int32 category ids (the dataset's category table); 0 where none."""
    depth_range: tuple[float, float] = (0.5, 5.0)
    """The depth sensor's (min, max) in metres; values at the limits carry no geometry."""
    heading_offset: float = 0.0
    """This camera's heading relative to the agent's body, radians CCW (a rig's 60° steps)."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Free-form provenance (which synthesizer made it, the pose it was imagined at, ...)."""

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])

    def with_(self, **changes: Any) -> View:
        return replace(self, **changes)


@dataclass
class Decision:
    """A planner's choice among options, with its reason and the raw model output."""

    choice: int
    """Index into the options given to the planner (0-based)."""
    reason: str = ""
    raw: Any = None
    """The unparsed reply, or the planner's internal scores."""
    fallback: bool = False
    """True when the choice is a recorded fallback rather than the planner's own answer."""
    usage: dict[str, Any] = field(default_factory=dict)
    """Token usage and call counts, where a model was called."""


@dataclass
class CycleRecord:
    """Everything one planning cycle saw and decided (what run folders and eval read of an agent)."""

    index: int
    step: int
    pose: dict[str, float]
    """The agent's pose in the episode frame at the cycle's start (dx right, dy forward, theta)."""
    proposals: list[dict[str, Any]] = field(default_factory=list)
    decision: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] = field(default_factory=dict)
    views: list[View] = field(default_factory=list, repr=False)
    imagined: list[View] = field(default_factory=list, repr=False)
    memory: dict[str, Any] | None = None
    """What the agent's place memory held at the cycle (keyframes, candidates, which options lead to
    explored space); None without one."""

    def to_dict(self) -> dict[str, Any]:
        out = {
            "index": self.index,
            "step": self.step,
            "pose": self.pose,
            "proposals": self.proposals,
            "decision": self.decision,
            "controller": self.controller,
        }
        if self.memory is not None:
            out["memory"] = self.memory
        return out
