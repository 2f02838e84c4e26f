"""The env API every adapter implements (the built-in world, Habitat, a robot driver).

Two faces over one simulator core:

* habitat-style: ``NavEnv.reset() -> obs``, ``step(action) -> obs``, ``episode_over``,
  ``get_metrics()``, ``current_episode``; ``Benchmark`` runs a habitat ``Agent`` on it.
* Gymnasium: ``envs.gym.ObjectNavGymEnv`` wraps any ``NavEnv``.

``NavEnv`` is everything run, eval and report code may call on any env. An env that can also show
its scene (a top-down map, the trajectory, world poses, the goal's view points) is also a
:class:`SceneIntrospection`; run folders draw the top-down picture only for such an env.

Observations follow ``imaginenav.core.observations``. Metrics use habitat's names
(``distance_to_goal``, ``success``, ``spl``, ``soft_spl``) plus ``num_steps``, ``collisions``.

May import: ``core``; adapters (``envs.builtin``, ``envs.habitat``) also ``world`` or their simulator.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from imaginenav.core.errors import InputError
from imaginenav.core.observations import CameraSpec
from imaginenav.core.types import View

__all__ = ["EpisodeSpec", "EpisodeRef", "GoalChangeError", "NavEnv", "TopDownMap", "SceneIntrospection"]


@dataclass
class EpisodeSpec:
    """What an agent may know of an episode (never the goal's location)."""

    episode_id: str
    scene_id: str
    object_category: str
    start_position: list[float]
    start_rotation: list[float]
    info: dict[str, Any] = field(default_factory=dict)


class EpisodeRef(Protocol):
    """What callers may read of an entry of ``NavEnv.episodes`` (an ``EpisodeSpec``, or a dataset's own episode)."""

    @property
    def episode_id(self) -> Any:
        """The id ``reset(episode_id=str(...))`` takes."""
        ...

    @property
    def scene_id(self) -> str: ...

    @property
    def object_category(self) -> str: ...


class GoalChangeError(InputError, ValueError):
    """``reset(goal=...)`` asked an env that cannot give an episode another goal category."""


@runtime_checkable
class NavEnv(Protocol):
    """A habitat-style ObjectNav environment."""

    camera_spec: CameraSpec
    """Intrinsics, camera height, depth range and rig headings of the observations."""
    category_table: dict[str, int]
    """Goal category name -> the id in ``obs['objectgoal']``."""

    @property
    def has_semantics(self) -> bool:
        """Whether observations carry the ``semantic`` and ``category`` channels."""
        ...

    @property
    def max_steps(self) -> int:
        """The episode step limit (habitat's ``environment.max_episode_steps``)."""
        ...

    @property
    def episodes(self) -> Sequence[EpisodeRef]:
        """The episodes ``reset()`` goes through, in order."""
        ...

    def episodes_with_goal(self, goal: str) -> Sequence[EpisodeRef]:
        """The episodes that ``reset(episode_id=..., goal=goal)`` can start; ``KeyError`` naming
        the goals there are when there is none."""
        ...

    def reset(self, episode_id: str | None = None, goal: str | None = None) -> dict[str, np.ndarray]:
        """Start the next episode (or ``episode_id``) and return its first observation.

        ``goal``: the episode with this goal category instead of its own; an env that cannot change
        a goal raises :class:`GoalChangeError` (a goal equal to the episode's own is no change)."""
        ...

    def step(self, action: int | Mapping[str, Any]) -> dict[str, np.ndarray]: ...

    @property
    def episode_over(self) -> bool: ...

    @property
    def current_episode(self) -> EpisodeSpec: ...

    def get_metrics(self) -> dict[str, Any]: ...

    def render_episode_pose(
        self, position: ArrayLike, yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0
    ) -> list[View]:
        """Render cameras at a pose in the current *episode frame* (oracle synthesizer)."""
        ...

    def close(self) -> None: ...


@dataclass
class TopDownMap:
    """The current scene from above, in world (x, z) metres (z down the page, as ``world.topdown``)."""

    navigable: np.ndarray
    """(rows, cols) bool; row i, column j is the cell whose corner nearest the origin lies at
    ``x = origin[0] + j * cell``, ``z = origin[1] + i * cell``."""
    origin: tuple[float, float]
    """World (x, z) of the grid's corner."""
    cell: float
    """Metres per cell."""
    plan: Any = None
    """The house itself where the env has it (the built-in world's ``world.scene.Scene``: rooms,
    walls, objects); None: the navigable grid is all there is to draw."""


@runtime_checkable
class SceneIntrospection(Protocol):
    """An env that can show its current episode's scene (for pictures, never for agents)."""

    def top_down_map(self) -> TopDownMap:
        """The current scene's floor from above."""
        ...

    @property
    def trajectory(self) -> np.ndarray:
        """(N, 3) positions of the current episode so far (start first), in its episode frame."""
        ...

    def episode_to_world_pose(self, position: ArrayLike, yaw: float) -> tuple[np.ndarray, float]:
        """An episode-frame (position, heading) in the world frame of ``top_down_map``."""
        ...

    def goal_view_points(self, category: str) -> np.ndarray:
        """(N, 3) world positions from which an object of ``category`` in the current scene counts as found."""
        ...
