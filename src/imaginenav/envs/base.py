"""The env API every adapter implements (the built-in world, Habitat, a robot driver).

Two faces over one simulator core:

* habitat-style: ``NavEnv.reset() -> obs``, ``step(action) -> obs``, ``episode_over``,
  ``get_metrics()``, ``current_episode``; ``Benchmark`` runs a habitat ``Agent`` on it.
* Gymnasium: ``envs.gym.ObjectNavGymEnv`` wraps any ``NavEnv``.

Observations follow ``imaginenav.core.observations``. Metrics use habitat's names
(``distance_to_goal``, ``success``, ``spl``, ``soft_spl``) plus ``num_steps``, ``collisions``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from imaginenav.core.observations import CameraSpec
from imaginenav.core.types import View


@dataclass
class EpisodeSpec:
    """What an agent may know of an episode (never the goal's location)."""

    episode_id: str
    scene_id: str
    object_category: str
    start_position: list[float]
    start_rotation: list[float]
    info: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class NavEnv(Protocol):
    """A habitat-style ObjectNav environment."""

    camera_spec: CameraSpec
    """Intrinsics, camera height, depth range and rig headings of the observations."""
    category_table: dict[str, int]
    """Goal category name -> the id in ``obs['objectgoal']``."""

    def reset(self) -> dict[str, np.ndarray]: ...

    def step(self, action: int | Mapping[str, Any]) -> dict[str, np.ndarray]: ...

    @property
    def episode_over(self) -> bool: ...

    @property
    def current_episode(self) -> EpisodeSpec: ...

    def get_metrics(self) -> dict[str, Any]: ...

    def render_episode_pose(
        self, position: Sequence[float], yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0
    ) -> list[View]:
        """Render cameras at a pose in the current *episode frame* (oracle synthesizer)."""
        ...

    def close(self) -> None: ...
