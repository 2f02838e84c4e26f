"""The semantic planner: the OFFLINE STAND-IN for the VLM planner.

It applies the paper's rule ("your choice should first be based on discovering navigation targets,
followed by the potential of unexplored areas", ImagineNav sec. 3.3) to the option views alone, with
no model: first the navigation target, counted as pixels of the target category in each option
view's ``category`` channel; if no option shows more than ``min_target_pixels`` of it, the potential
of unexplored areas, measured as how far the view is open ahead (per column, the median depth of a
band of rows around the horizon; the mean over columns; pixels at the sensor's max range count as
max range, i.e. far). Ties go to the lower option index.

It reads nothing but the option views (never the house's layout or object list) and, where the
agent has a place memory, what it says of each option: among options that do not show the target,
one that leads to space not visited yet goes before one that leads back to explored space. Where the
target pixels come from is ``SemanticPlannerConfig.semantics``:

* ``"labels"`` (oracle perception): the views' ``category`` channel, so it needs a synthesizer whose
  views carry one (``warp``, ``oracle``); a diffusion server's imagined images have none, and the
  planner says so;
* ``"learned"``: the segmentation model run on each option's (imagined) RGB, all options in one
  batched forward (:mod:`imaginenav.perception.segmenter`); any synthesizer feeds it, and what
  counts is what can be recognised in the imagined pixels.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.categories import SemanticsRequiredError, resolve_category_id
from imaginenav.core.errors import PlannerInputError
from imaginenav.core.perception import DEFAULT_PERCEPTION, PERCEPTION_PLANNER_SEMANTICS
from imaginenav.core.protocols import Option, Planner
from imaginenav.core.types import Decision, View

__all__ = [
    "PLANNER_SEMANTICS",
    "SemanticPlannerConfig",
    "SemanticPlanner",
]

PLANNER_SEMANTICS = ("labels", "learned")
"""Where the semantic planner's target pixels come from: the oracle's labels, or the learned model."""


@dataclass
class SemanticPlannerConfig:
    """Settings of the semantic stand-in planner."""

    min_target_pixels: int = 30
    """An option 'shows the target' when more than this many of its pixels have the target category."""
    band: tuple[float, float] = (0.35, 0.65)
    """Rows (fractions of the height, top to bottom) whose depth measures how open the view is ahead;
    the default straddles the horizon at camera height, where walls and furniture stop the eye."""
    semantics: str = PERCEPTION_PLANNER_SEMANTICS[DEFAULT_PERCEPTION]
    """Where target pixels come from: "labels" (the views' category channel: oracle perception) or
    "learned" (the segmentation model on each option's RGB); the default follows
    ``core.perception.DEFAULT_PERCEPTION``."""
    perception_checkpoint: str | None = None
    """With semantics="learned": the segmentation checkpoint (None: the packaged one)."""


class SemanticPlanner(Planner):
    """Offline stand-in for the VLM planner: target pixels first, then free space ahead."""

    name = "semantic"
    needs_semantics = True
    """With semantics="labels" it reads the options' category channel: the agent's builder refuses a
    synthesizer without one (False with semantics="learned")."""

    def __init__(
        self,
        config: SemanticPlannerConfig | None = None,
        category_table: Mapping[str, int] | None = None,
        segmenter: Any = None,
    ) -> None:
        """``segmenter``: with semantics="learned", a ready segmenter instead of the checkpoint's (tests)."""
        self.config = config or SemanticPlannerConfig()
        lo, hi = self.config.band
        if not 0.0 <= lo < hi <= 1.0:
            raise ValueError(f"SemanticPlannerConfig.band must satisfy 0 <= lo < hi <= 1, got {self.config.band}")
        if self.config.semantics not in PLANNER_SEMANTICS:
            raise ValueError(f"SemanticPlannerConfig.semantics must be one of {PLANNER_SEMANTICS}, got {self.config.semantics!r}")
        self.category_table: dict[str, int] | None = dict(category_table) if category_table is not None else None
        self.segmenter: Any = None
        if self.config.semantics == "learned":
            self.needs_semantics = False
            if segmenter is None:
                from imaginenav.perception.segmenter import shared_segmenter

                segmenter = shared_segmenter(self.config.perception_checkpoint)
            self.segmenter = segmenter

    def set_category_table(self, table: Mapping[str, int]) -> None:
        """Category name -> id of the views' ``category`` channel (e.g. ``env.category_table``)."""
        self.category_table = dict(table)

    def choose(self, target: str, options: Sequence[Option]) -> Decision:
        if len(options) == 0:
            raise PlannerInputError("SemanticPlanner.choose got no options")
        if self.segmenter is not None:
            target_id = self.segmenter.class_index(target, "SemanticPlanner")
            classes = self.segmenter.segment([option.view for option in options])
            target_pixels = [int(np.count_nonzero(c == target_id)) for c in classes]
        else:
            for i, option in enumerate(options):
                if option.view.category is None:
                    raise SemanticsRequiredError(
                        f"option {i} has no category channel: the semantic planner with semantics='labels' needs a "
                        f"synthesizer with semantics (warp or oracle); with semantics='learned' it reads the RGB"
                    )
            target_id = resolve_category_id(target, self.category_table, "SemanticPlanner")
            target_pixels = [int(np.count_nonzero(option.view.category == target_id)) for option in options]
        free_space = [self.free_space(option.view) for option in options]
        raw: dict[str, Any] = {
            "target": target,
            "target_id": target_id,
            "target_pixels": target_pixels,
            "free_space_m": free_space,
        }
        if self.segmenter is not None:
            raw["semantics"] = "learned"  # labels-path records stay as they were

        threshold = self.config.min_target_pixels
        if max(target_pixels) > threshold:
            # Most target pixels; then more free space; then the lower index.
            choice = min(range(len(options)), key=lambda i: (-target_pixels[i], -round(free_space[i], 3), i))
            raw["rule"] = "target"
            reason = (
                f"Option {choice + 1} shows the most of the target '{target}': {target_pixels[choice]} pixels "
                f"(per option: {target_pixels}); the rule puts a visible navigation target first."
            )
        else:
            explored = [bool(o.memory is not None and o.memory.explored) for o in options]
            choice = min(range(len(options)), key=lambda i: (explored[i], -round(free_space[i], 3), i))
            raw["rule"] = "free_space"
            if any(o.memory is not None for o in options):
                raw["explored"] = explored
            reason = (
                f"No option shows the target '{target}' (at most {max(target_pixels)} pixels, threshold {threshold}); "
                f"option {choice + 1} looks the most open ahead, mean free distance {free_space[choice]:.2f} m "
                f"(per option: {', '.join(f'{f:.2f}' for f in free_space)} m), the most potential for unexplored areas."
            )
            if explored[choice] is False and any(explored):
                reason += f" Options {[i + 1 for i, e in enumerate(explored) if e]} lead back to explored space."
        return Decision(choice=choice, reason=reason, raw=raw)

    def free_space(self, view: View) -> float:
        """How open the view is ahead, metres: mean over columns of the band's median depth."""
        depth = np.asarray(view.depth, dtype=np.float32)
        if depth.ndim != 2:
            raise PlannerInputError(f"view depth must be (H, W), got shape {depth.shape}")
        h = depth.shape[0]
        lo, hi = self.config.band
        top, bottom = int(round(lo * h)), max(int(round(hi * h)), int(round(lo * h)) + 1)
        band = depth[top:bottom]
        max_depth = float(view.depth_range[1])
        # Not-finite or non-positive depth carries no geometry: count it as far, like max range.
        band = np.where(np.isfinite(band) & (band > 0), np.minimum(band, max_depth), max_depth)
        return float(np.median(band, axis=0).mean())


# -- building from options (compose registry entry) --
def build_semantic_planner(options: Mapping[str, Any], ctx: BuildContext) -> SemanticPlanner:
    """The ``semantic`` planner: ``options`` are :class:`SemanticPlannerConfig` fields."""
    return SemanticPlanner(config_of(SemanticPlannerConfig, options), category_table=ctx.category_table)
