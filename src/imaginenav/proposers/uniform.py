"""Fixed-distance proposers: the paper's ablations without Where2Imagine (table 2).

"w/o Where2Imagine": six waypoints two metres away along each view's direction (2 m is about what
T = 11 gives, the paper says). "w/o imagination": the same poses, with the current views shown to
the planner instead of imagined ones; that choice is the agent's, the proposer only says so through
``uses_imagination``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.geometry import RelativePose
from imaginenav.core.protocols import Proposal
from imaginenav.core.types import View
from imaginenav.proposers.common import PullBackProposer

__all__ = ["UniformProposer", "NoImaginationProposer"]


class UniformProposer(PullBackProposer):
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
        super().__init__(pull_back=pull_back, margin=margin, agent_radius=agent_radius, camera_height=camera_height)

    def propose(self, views: Sequence[View]) -> list[Proposal]:
        return self._pull_back_all(views, (RelativePose(0.0, self.distance, 0.0) for _ in views))


class NoImaginationProposer(UniformProposer):
    """The uniform poses, flagged: the agent shows the current views, not imagined ones."""

    uses_imagination: bool = False


# -- building from options (compose registry entry) --
def build_uniform_proposer(options: Mapping[str, Any], ctx: BuildContext) -> UniformProposer:
    """The ``uniform`` proposer: ``options`` are its keyword arguments; the camera height is the env's."""
    return UniformProposer(
        camera_height=ctx.camera_spec.camera_height, **keyword_options(UniformProposer, options, given=("camera_height",))
    )


def build_no_imagination_proposer(options: Mapping[str, Any], ctx: BuildContext) -> NoImaginationProposer:
    """The ``none`` proposer (w/o Imagination): as ``uniform``, flagged as not imagining."""
    return NoImaginationProposer(
        camera_height=ctx.camera_spec.camera_height,
        **keyword_options(NoImaginationProposer, options, given=("camera_height",)),
    )
