"""One small Protocol per pluggable part, with the capabilities it declares. Implementations live elsewhere.

Components take one another by these types (the ImagineNav agent's constructor names one per
part), and what a caller may rely on is a member here, never something probed with ``hasattr``:

* a :class:`WaypointProposer` returns :class:`Proposal` s (each says whether it was pulled back to
  free space) and declares ``uses_imagination``;
* a :class:`ViewSynthesizer` declares ``has_semantics`` and has ``imagine_batch``;
* a :class:`Planner` declares ``needs_semantics``; a :class:`PointGoalController` has ``status``;
* a component that needs the simulator is :class:`EnvBound` (``bind(env)``); an agent that keeps
  what it did is :class:`RecordsHistory` (``history``, ``events``).

An implementation may subclass its Protocol explicitly to inherit the defaults written here
(``imagine_batch`` imagines one view after another, ``uses_imagination`` is True,
``needs_semantics`` False); a class that does not must define every member itself.

May import: ``core`` only (geometry, observations, types).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from imaginenav.core.geometry import RelativePose
from imaginenav.core.observations import CameraSpec
from imaginenav.core.types import CycleRecord, Decision, View

__all__ = [
    "LoadsWeights",
    "UsesPrompts",
    "missing_members",
    "PoseRenderer",
    "EpisodePoseRenderer",
    "Proposal",
    "WaypointProposer",
    "ViewSynthesizer",
    "Option",
    "Planner",
    "Detection",
    "TargetDetector",
    "ConfirmsTarget",
    "PointGoalController",
    "EnvBound",
    "Agent",
    "RecordsHistory",
    "ReportsSeenArea",
    "ReportsGoalDistance",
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
class EpisodePoseRenderer(Protocol):
    """Renders cameras at a pose in the current *episode frame* (every ``envs.base.NavEnv`` does)."""

    camera_spec: CameraSpec
    """The cameras rendered (their height above the floor position given)."""

    def render_episode_pose(
        self, position: ArrayLike, yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0
    ) -> list[View]:
        """One view per heading offset (radians CCW), posed in the episode frame."""
        ...


@dataclass(frozen=True)
class Proposal:
    """One waypoint a proposer proposes for one view."""

    pose: RelativePose
    """In the frame of the view's camera (``dy`` along its level viewing direction, ``dx`` to its right)."""
    pulled_back: bool = False
    """True when the proposer moved the waypoint back toward the camera, out of an obstacle."""


@runtime_checkable
class WaypointProposer(Protocol):
    """Proposes one waypoint per view, in the frame of that view's camera."""

    uses_imagination: bool = True
    """False: the planner is to see the current views, not views imagined at the proposals (the
    paper's "w/o imagination" ablation); the agent's builder reads it."""

    def propose(self, views: Sequence[View]) -> list[Proposal]:
        """One proposal per view, in the views' order."""
        ...


@runtime_checkable
class ViewSynthesizer(Protocol):
    """Imagines the view from a pose relative to a source view's camera."""

    has_semantics: bool
    """Whether imagined views carry a semantic channel (the semantic stand-in planner needs it)."""

    def imagine(self, view: View, pose: RelativePose) -> View: ...

    def imagine_batch(self, views: Sequence[View], poses: Sequence[RelativePose]) -> list[View]:
        """One imagined view per (view, pose) pair; by default :meth:`imagine` on each in turn
        (a model that batches overrides it)."""
        if len(views) != len(poses):
            raise ValueError(f"imagine_batch got {len(views)} views but {len(poses)} poses")
        return [self.imagine(view, pose) for view, pose in zip(views, poses)]


@dataclass
class Option:
    """One choice offered to a planner: an (imagined or current) view and where it leads."""

    view: View
    pose: RelativePose
    """The waypoint in the agent's body frame (what the controller will drive to)."""
    label: str = ""
    """A name for logs (the agent's: the view's place in the panorama, from 1); planners number
    the options they are given 1..n themselves."""
    imagined: bool = True
    """Whether ``view`` is imagined at the waypoint; False: a current view (the no-imagination
    ablation), which a planner must not describe as imagined."""
    memory: Any = None
    """What the agent's place memory says of the waypoint (``agents.memory.OptionMemory``: whether
    it leads to explored space, and since how many steps); None without a memory."""


@runtime_checkable
class Planner(Protocol):
    """Picks the most promising option for finding ``target``."""

    needs_semantics: bool = False
    """True when it reads the option views' ``category`` channel (so the views' synthesizer must
    have ``has_semantics``)."""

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
class ConfirmsTarget(Protocol):
    """A detector that can answer the narrow question asked before STOP: is the target right here,
    in these views? (The VLM detector asks its model yes or no.)"""

    def confirm(self, target: str, views: Sequence[View]) -> bool: ...


@runtime_checkable
class PointGoalController(Protocol):
    """Drives to a sub-goal given in the agent's frame at reset, tracked by odometry after."""

    status: str
    """Where the current sub-goal stands: 'running' while driving, then why it ended (the geometric
    controller: 'reached' or 'gave_up'; VER: 'reached', 'policy_stop' or 'budget')."""

    def reset(self, goal: RelativePose, obs: Mapping[str, Any] | None = None) -> None: ...

    def act(self, obs: Mapping[str, Any]) -> int | None:
        """The next action id, or None when the sub-goal is reached or given up."""
        ...


@runtime_checkable
class EnvBound(Protocol):
    """A component that needs the env itself (the oracle synthesizer renders through it); whoever
    builds it calls ``bind(env)`` once the env exists, before the first episode."""

    def bind(self, env: Any) -> None:
        """Attach ``env`` (an ``envs.base.NavEnv``); raises ``TypeError`` for an env it cannot use."""
        ...


@runtime_checkable
class Agent(Protocol):
    """habitat-lab's ``habitat.Agent`` contract: ``reset()`` then ``act(observations)`` each step."""

    def reset(self) -> None: ...

    def act(self, observations: Mapping[str, Any]) -> int | dict[str, int]: ...


@runtime_checkable
class RecordsHistory(Protocol):
    """An agent that keeps what its episode did (run folders and eval read it); ``reset()`` clears it."""

    history: list[CycleRecord]
    """One record per planning cycle, in order."""
    events: list[dict[str, Any]]
    """Everything else worth recording (target seen, approach, stop), each with its ``step`` and ``event``."""


@runtime_checkable
class ReportsSeenArea(Protocol):
    """An env that can say how much floor its current episode's trajectory revealed (eval reports it
    beside the revisits; ``world.coverage`` defines it as habitat's fog of war does)."""

    def seen_area_m2(self) -> float:
        """Navigable floor area (m²) seen so far in the current episode."""
        ...


@runtime_checkable
class ReportsGoalDistance(Protocol):
    """An env that can say how far from the goal the agent was at a past step of the episode (eval
    tells a refused STOP that would have failed from one that would have succeeded)."""

    def distance_to_goal_at_step(self, step: int) -> float:
        """Geodesic distance (m) to the nearest view point of the goal after ``step`` actions."""
        ...


@runtime_checkable
class UsesPrompts(Protocol):
    """A component that sends prompt templates to a model (run records hash them)."""

    def prompt_hashes(self) -> dict[str, str]:
        """sha256 of each prompt template's text, by the template's name."""
        ...


@runtime_checkable
class LoadsWeights(Protocol):
    """A component that loaded a weights file (run records hash it)."""

    checkpoint_path: Path
    """The weights file it loaded."""


def missing_members(obj: Any, protocol: type) -> list[str]:
    """The members of ``protocol`` (attributes and methods it declares) that ``obj`` lacks, for the
    error that names them when a component does not implement its kind's Protocol."""
    names: set[str] = set()
    for klass in protocol.__mro__:
        if klass in (object, Protocol, Generic):
            continue
        names.update(getattr(klass, "__annotations__", {}))
        names.update(k for k, v in vars(klass).items() if not k.startswith("_") and (callable(v) or isinstance(v, property)))
    return sorted(n for n in names if not hasattr(obj, n))
