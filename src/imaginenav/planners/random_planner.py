"""The random planner: a uniformly random option (the floor every planner must beat)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.errors import PlannerInputError
from imaginenav.core.protocols import Option, Planner
from imaginenav.core.types import Decision

__all__ = ["RandomPlanner"]


class RandomPlanner(Planner):
    """Chooses uniformly at random; seeded, so a run is reproducible."""

    name = "random"

    def __init__(self, seed: int | None = 0) -> None:
        self.seed = seed
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        """Restart the random stream (from ``seed``, or the constructor's)."""
        self._rng = np.random.default_rng(self.seed if seed is None else seed)

    def choose(self, target: str, options: Sequence[Option]) -> Decision:
        if len(options) == 0:
            raise PlannerInputError("RandomPlanner.choose got no options")
        choice = int(self._rng.integers(len(options)))
        return Decision(
            choice=choice,
            reason=f"Option {choice + 1} of {len(options)}, drawn uniformly at random (random baseline).",
            raw={"seed": self.seed},
        )


# -- building from options (compose registry entry) --
def build_random_planner(options: Mapping[str, Any], ctx: BuildContext) -> RandomPlanner:
    """The ``random`` planner, seeded with ``options["seed"]`` or the run's seed."""
    return RandomPlanner(seed=keyword_options(RandomPlanner, options).get("seed", ctx.seed))
