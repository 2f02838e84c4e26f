"""Fixed-distance proposers: the paper's ablations without Where2Imagine (table 2).

"w/o Where2Imagine": six waypoints two metres away along each view's direction (2 m is about what
T = 11 gives, the paper says). "w/o imagination": the same poses, with the current views shown to
the planner instead of imagined ones; that choice is the agent's, the proposer only says so through
``uses_imagination``.
"""

from __future__ import annotations

from typing import Sequence

from imaginenav.core.geometry import RelativePose
from imaginenav.core.types import View
from imaginenav.proposers.common import pull_back_to_free

__all__ = ["UniformProposer", "NoImaginationProposer"]


class UniformProposer:
    """``distance`` metres straight ahead of every view (heading unchanged), pulled back to free space."""

    uses_imagination: bool = True

    def __init__(
        self,
        distance: float = 2.0,
        *,
        pull_back: bool = True,
        margin: float = 0.3,
        agent_radius: float = 0.18,
        camera_height: float | None = None,
    ) -> None:
        if distance <= 0:
            raise ValueError(f"distance must be positive, got {distance}")
        self.distance = float(distance)
        self.pull_back_enabled = bool(pull_back)
        self.margin = float(margin)
        self.agent_radius = float(agent_radius)
        self.camera_height = camera_height
        self.last_pulled_back: list[bool] = []

    def pull_back(self, view: View, pose: RelativePose) -> tuple[RelativePose, bool]:
        """The proposer's pull-back (a no-op when disabled)."""
        if not self.pull_back_enabled:
            return pose, False
        return pull_back_to_free(
            view, pose, margin=self.margin, agent_radius=self.agent_radius, camera_height=self.camera_height
        )

    def propose(self, views: Sequence[View]) -> list[RelativePose]:
        poses, pulled = [], []
        for view in views:
            pose, moved = self.pull_back(view, RelativePose(0.0, self.distance, 0.0))
            poses.append(pose)
            pulled.append(moved)
        self.last_pulled_back = pulled
        return poses


class NoImaginationProposer(UniformProposer):
    """The uniform poses, flagged: the agent shows the current views, not imagined ones."""

    uses_imagination: bool = False
