"""The paper's high-level planner: a VLM picks one of the imagined views (section 3.3, appendix A.1).

The option views are stitched into one grid image, each tile headed by its option number (the
paper's option labels); the prompt gives the goal, one line per option, the paper's rule ("Your
choice should first be based on discovering navigation targets, followed by the potential of
unexplored areas...") and the answer format ``{"Reason": ..., "Choice": k}`` with options numbered
from 1. One template per ablation: ``prompts/choose_view.txt`` for imagined views and
``prompts/choose_current_view.txt`` for current ones (the no-imagination row; ``Option.imagined``
says which). ``show_poses`` (ours, off as in the paper) adds each option's relative pose to its
line and its tile header. With the agent's place memory (``memory='keyframes'``) each option's line
also says whether it leads back to explored space and how many steps ago the agent was there
(``Option.memory``); without one the prompt is the paper's. A reply that cannot be parsed, or names no option, is asked again once with a short
correction; if that fails too, or the server fails after the client's retries, the planner makes a
recorded fallback choice: the option with the most free space ahead in its view's depth. A call the
client refuses without sending (circuit open, a VLM time budget spent) falls back at once, its
reason recorded ("circuit open", ...). The reply is untrusted text: what the decision keeps of it
(the reason, a parse error quoting it) passes through the client's redaction of the API key.

Configuration errors (:class:`~imaginenav.vlm.client.VLMConfigError`) and a reached budget
(:class:`~imaginenav.vlm.client.VLMBudgetExceeded`) are raised, not hidden behind fallbacks: both
mean the run cannot measure what it is meant to.
"""

from __future__ import annotations

import hashlib
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imaginenav.core.build import BuildContext
from imaginenav.core.errors import PlannerInputError
from imaginenav.core.protocols import Option, Planner
from imaginenav.core.types import Decision, View
from imaginenav.vlm.client import ExchangeLog, VLMClient, VLMConfig, VLMRequestError, VLMUnavailable, load_prompt
from imaginenav.vlm.components import goal_display_name, render_template, vlm_component_config
from imaginenav.vlm.parsing import ReplyParseError, parse_choice_reply
from imaginenav.vlm.stitch import format_pose_label, pose_numbers, stitch_options

__all__ = [
    "VLMPlannerConfig",
    "VLMPlanner",
    "free_space_ahead",
]

logger = logging.getLogger(__name__)


@dataclass
class VLMPlannerConfig:
    """The VLM planner's settings."""

    vlm: VLMConfig = field(default_factory=VLMConfig)
    """Endpoint, model, retries, cache and budget of the model called."""
    prompt_template: str = "choose_view.txt"
    """The prompt for imagined views: a shipped prompt name (``imaginenav/prompts/``) or a path;
    ``$goal``, ``$num_options``, ``$options``, ``$pose_note``."""
    current_views_template: str = "choose_current_view.txt"
    """The prompt for current views (the no-imagination ablation: options with ``imagined=False``);
    the same placeholders."""
    show_poses: bool = False
    """Show each option's relative pose (dx, dy, heading) in its prompt line and tile header. Off by
    default: the paper's VLM sees option labels only."""
    correction_template: str = "choose_view_correction.txt"
    """The re-ask message after a bad reply; ``$problem``, ``$num_options``."""
    system_prompt: str | None = None
    """Optional system message (the paper puts everything in the user prompt)."""
    columns: int = 3
    """Tiles per row of the stitched image (six options: a 3x2 grid)."""
    tile: tuple[int, int] | None = None
    """(width, height) each option view is resized to when stitched; None keeps the first view's size."""
    reask: bool = True
    """Ask once more, with a correction, after a reply that names no valid option."""
    memory_thumbnails: bool = False
    """With the agent's place memory: send a second image, a strip of what the agent saw at the
    places the options that lead back to explored space lead to (one keyframe thumbnail each,
    headed by the option number; about 64 px a tile, so a few hundred image tokens at most)."""
    free_space_rows: tuple[float, float] = (0.5, 0.75)
    """Fallback: rows (fractions of the height) of the band whose median depth scores an option.
    Just below the horizon a camera at 0.88 m sees the floor 1.5 m and more ahead when it is free."""
    free_space_columns: tuple[float, float] = (1.0 / 3.0, 2.0 / 3.0)
    """Fallback: columns (fractions of the width) of that band, the centre third."""


def free_space_ahead(
    view: View,
    rows: tuple[float, float] = (0.5, 0.75),
    columns: tuple[float, float] = (1.0 / 3.0, 2.0 / 3.0),
) -> float:
    """Median depth (m) of the central lower-middle band of ``view``; readings at max range count as free.

    Non-finite and non-positive readings (holes in a synthesized view) are ignored; a band with no
    valid reading scores 0.
    """
    depth = np.asarray(view.depth, dtype=np.float32)
    if depth.ndim == 3:
        depth = depth[..., 0]
    if depth.ndim != 2 or depth.size == 0:
        return 0.0
    height, width = depth.shape
    r0, r1 = int(rows[0] * height), max(int(rows[0] * height) + 1, int(math.ceil(rows[1] * height)))
    c0, c1 = int(columns[0] * width), max(int(columns[0] * width) + 1, int(math.ceil(columns[1] * width)))
    band = depth[r0:r1, c0:c1]
    valid = band[np.isfinite(band) & (band > 0)]
    if valid.size == 0:
        return 0.0
    max_range = float(view.depth_range[1])
    return float(np.median(np.minimum(valid, max_range)))


class VLMPlanner(Planner):
    """``Planner`` over an OpenAI-compatible VLM; see the module docstring."""

    def __init__(self, config: VLMPlannerConfig | None = None, client: VLMClient | None = None) -> None:
        self.config = config or VLMPlannerConfig()
        self.client = client if client is not None else VLMClient(self.config.vlm)
        self._template = load_prompt(self.config.prompt_template)
        self._current_template = load_prompt(self.config.current_views_template)
        self._correction = load_prompt(self.config.correction_template)

    def __repr__(self) -> str:
        return f"VLMPlanner(client={self.client!r}, prompt={self.config.prompt_template!r})"

    def prompt_hashes(self) -> dict[str, str]:
        """sha256 of the prompt templates' texts, by name (``core.protocols.UsesPrompts``)."""
        texts = {
            self.config.prompt_template: self._template,
            self.config.current_views_template: self._current_template,
            self.config.correction_template: self._correction,
        }
        return {name: hashlib.sha256(text.encode("utf-8")).hexdigest() for name, text in texts.items()}

    def option_labels(self, options: Sequence[Option]) -> list[str]:
        """Tile headers: the option number (1-based), with its relative pose when ``show_poses``."""
        if self.config.show_poses:
            return [format_pose_label(index + 1, option.pose) for index, option in enumerate(options)]
        return [str(index + 1) for index in range(len(options))]

    def build_prompt(self, target: str, options: Sequence[Option]) -> str:
        """The prompt text for ``target`` and ``options`` (numbered 1..N): the current-views
        template when the options' views are not imagined."""
        lines = []
        for index, option in enumerate(options):
            line = f"Option {index + 1}"
            if self.config.show_poses:
                dx, dy, theta_deg = pose_numbers(option.pose)
                line += f": dx {dx:+.2f} m, dy {dy:+.2f} m, heading {theta_deg:+.0f} deg ({option.pose.distance:.2f} m away)"
            if option.memory is not None:
                # The agent's place memory (memory='keyframes'): a short line, about 12 tokens an option.
                line += ("; " if self.config.show_poses else ": ") + option.memory.describe()
            lines.append(line)
        imagined = all(option.imagined for option in options)
        if not imagined and any(option.imagined for option in options):
            raise PlannerInputError("options mix imagined and current views; one prompt describes one kind")
        pose_note = (
            " and the waypoint's position relative to you now (dx: metres to your right, dy: metres forward, "
            "and the change of heading in degrees, positive to the left)"
            if self.config.show_poses
            else ""
        )
        strip = self._memory_strip_options(options)
        if strip:
            lines.append(
                f"A second image shows what you saw before at the places that options {', '.join(str(i + 1) for i in strip)} "
                "lead back to."
            )
        name = self.config.prompt_template if imagined else self.config.current_views_template
        return render_template(
            self._template if imagined else self._current_template,
            name,
            goal=goal_display_name(target),
            num_options=len(options),
            options="\n".join(lines),
            pose_note=pose_note,
        )

    def _memory_strip_options(self, options: Sequence[Option]) -> list[int]:
        """Indices of the options whose place-memory thumbnail goes in the strip (``memory_thumbnails``)."""
        if not self.config.memory_thumbnails:
            return []
        return [i for i, o in enumerate(options) if o.memory is not None and getattr(o.memory, "thumbnail", None) is not None]

    def memory_strip(self, options: Sequence[Option]) -> np.ndarray | None:
        """The second image (``memory_thumbnails``): the thumbnails of the places explored options
        lead back to, headed by the option number, in one row; None when there is none."""
        strip = self._memory_strip_options(options)
        if not strip:
            return None
        return stitch_options([options[i].memory.thumbnail for i in strip], [str(i + 1) for i in strip], columns=len(strip))

    def _images(self, options: Sequence[Option]) -> list[np.ndarray]:
        """What a request carries: the stitched options, then the memory strip when there is one."""
        image = self.stitch(options)
        strip = self.memory_strip(options)
        return [image] if strip is None else [image, strip]

    def stitch(self, options: Sequence[Option], highlight: int | None = None) -> np.ndarray:
        """The stitched, labelled option image sent to the model (``highlight`` frames one tile)."""
        return stitch_options(
            [option.view.rgb for option in options],
            self.option_labels(options),
            columns=self.config.columns,
            tile=self.config.tile,
            highlight=highlight,
        )

    def choose(self, target: str, options: Sequence[Option]) -> Decision:
        if len(options) == 0:
            raise PlannerInputError(f"no options to choose from for target {target!r}")
        if len(options) == 1:
            return Decision(choice=0, reason="only one option", raw={"replies": [], "errors": []}, usage=ExchangeLog().usage)
        prompt = self.build_prompt(target, options)
        images = self._images(options)
        exchange = ExchangeLog()
        system = self.config.system_prompt
        try:
            reply = self.client.chat(prompt, images, system=system)
            exchange.add(reply)
            try:
                return self._decision(parse_choice_reply(reply.text, len(options)), exchange)
            except ReplyParseError as exc:
                problem = self.client.redact(exc.reason)
                exchange.errors.append(f"reply 1: {problem}")
                logger.info("VLM reply unusable (%s)%s", problem, "; asking again" if self.config.reask else "")
                if not self.config.reask:
                    return self._fallback(options, exchange, f"bad reply ({problem})")
                correction = render_template(
                    self._correction, self.config.correction_template, problem=problem, num_options=len(options)
                )
            reply = self.client.chat(prompt, images, system=system, followups=[(reply.text, correction)])
            exchange.add(reply)
            try:
                return self._decision(parse_choice_reply(reply.text, len(options)), exchange)
            except ReplyParseError as exc:
                problem = self.client.redact(exc.reason)
                exchange.errors.append(f"reply 2: {problem}")
                return self._fallback(options, exchange, f"bad reply after a re-ask ({problem})")
        except VLMUnavailable as exc:  # Refused without a request: fall back at once.
            exchange.add_failure(exc)
            return self._fallback(options, exchange, exc.reason)
        except VLMRequestError as exc:
            exchange.add_failure(exc)
            status = f", HTTP {exc.status_code}" if exc.status_code else ""
            return self._fallback(options, exchange, f"VLM request failed ({exc.kind}{status})")

    def _decision(self, parsed: Any, exchange: ExchangeLog) -> Decision:
        return Decision(
            choice=parsed.choice,
            # Redacted again after parsing: JSON escapes ("\u0073k-...") can spell a key the raw text hid.
            reason=self.client.redact(parsed.reason),
            raw={"replies": exchange.replies, "errors": exchange.errors},
            fallback=False,
            usage=exchange.usage,
        )

    def _fallback(self, options: Sequence[Option], exchange: ExchangeLog, why: str) -> Decision:
        config = self.config
        free = [free_space_ahead(option.view, config.free_space_rows, config.free_space_columns) for option in options]
        # Ties (all at max range, or no depth at all) go to the waypoint that reaches farthest.
        choice = max(range(len(options)), key=lambda i: (round(free[i], 3), options[i].pose.distance, -i))
        reason = f"fallback: {why}; option {choice + 1} has the most free space ahead ({free[choice]:.2f} m)"
        logger.warning("VLM planner %s", reason)
        return Decision(
            choice=choice,
            reason=reason,
            raw={"replies": exchange.replies, "errors": exchange.errors, "free_space_m": free},
            fallback=True,
            usage=exchange.usage,
        )


# -- building from options (compose registry entry) --
def build_vlm_planner(options: Mapping[str, Any], ctx: BuildContext) -> VLMPlanner:
    """The ``vlm`` planner: ``options`` are :class:`VLMPlannerConfig` and :class:`VLMConfig` fields."""
    return VLMPlanner(vlm_component_config(VLMPlannerConfig, options))
