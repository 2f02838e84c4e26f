"""A target detector that asks the VLM whether, and where, the goal is in the current views.

One call per ``detect``: the views are stitched into one labelled grid (as the planner's options) and
the model answers ``{"Visible": bool, "View": k, "Pixel": [u, v]}`` with ``k`` from 1 and the pixel
in that view's own tile. One stitched call rather than one per view: six times fewer requests and
round trips each cycle at about the same image tokens (tokens grow with pixels either way), and the
model can compare the views before it commits to one. The price is a coarser pixel (the model
localises within a tile of a grid); the agent only uses it to aim its approach and read the depth.

A reply that cannot be parsed is asked again once with a correction; still bad, a failed request, or
one the client refused (circuit open, time budget spent): no detection, and the problem is kept in
:attr:`VLMDetector.last_record`. What the record keeps of a reply passes through the client's redaction.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from imaginenav.core.build import BuildContext
from imaginenav.core.errors import InputError
from imaginenav.core.protocols import Detection, TargetDetector
from imaginenav.core.types import View
from imaginenav.vlm.client import ExchangeLog, VLMClient, VLMConfig, VLMRequestError, load_prompt
from imaginenav.vlm.components import goal_display_name, render_template, vlm_component_config
from imaginenav.vlm.parsing import ParsedDetection, ReplyParseError, parse_detection_reply, parse_yes_no_reply
from imaginenav.vlm.stitch import stitch_options

__all__ = ["VLMDetectorConfig", "VLMDetector", "DetectionRecord", "DetectorInputError"]

logger = logging.getLogger(__name__)


class DetectorInputError(InputError, ValueError):
    """Views a detector cannot look at (none given, say)."""


@dataclass
class VLMDetectorConfig:
    """The VLM detector's settings."""

    vlm: VLMConfig = field(default_factory=VLMConfig)
    """Endpoint, model, retries, cache and budget of the model called."""
    prompt_template: str = "detect_target.txt"
    """Shipped prompt name or a path; ``$goal``, ``$num_views``, ``$width``, ``$height``,
    ``$max_column``, ``$max_row``."""
    correction_template: str = "detect_target_correction.txt"
    """The re-ask message after a bad reply; ``$problem`` and the same sizes."""
    system_prompt: str | None = None
    """Optional system message."""
    columns: int = 3
    """Tiles per row of the stitched image."""
    tile: tuple[int, int] | None = None
    """(width, height) each view is resized to; None keeps the first view's size. The model's pixel
    is in tile coordinates and is scaled back to each view's own size."""
    reask: bool = True
    """Ask once more, with a correction, after an unusable reply."""
    confirm_template: str = "confirm_target.txt"
    """The narrow yes/no question asked before STOP (``confirm``); ``$goal``."""


@dataclass
class DetectionRecord:
    """Everything one ``detect`` call did: the answer, the raw replies and any problem."""

    target: str
    detections: list[Detection]
    reason: str = ""
    replies: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    usage: dict[str, Any] = field(default_factory=dict)
    failed: bool = False
    """True when no usable answer came (bad replies or a failed request)."""


class VLMDetector(TargetDetector):
    """``TargetDetector`` over an OpenAI-compatible VLM; see the module docstring."""

    def __init__(self, config: VLMDetectorConfig | None = None, client: VLMClient | None = None) -> None:
        self.config = config or VLMDetectorConfig()
        self.client = client if client is not None else VLMClient(self.config.vlm)
        self._template = load_prompt(self.config.prompt_template)
        self._correction = load_prompt(self.config.correction_template)
        self._confirm = load_prompt(self.config.confirm_template)
        self.last_record: DetectionRecord | None = None
        self.failures = 0
        """Calls that ended without a usable answer."""

    def __repr__(self) -> str:
        return f"VLMDetector(client={self.client!r}, failures={self.failures})"

    def tile_size(self, views: Sequence[View]) -> tuple[int, int]:
        return self.config.tile or (views[0].width, views[0].height)

    def build_prompt(self, target: str, views: Sequence[View]) -> str:
        width, height = self.tile_size(views)
        return render_template(self._template, self.config.prompt_template, **self._values(target, views, width, height))

    def stitch(self, views: Sequence[View]) -> Any:
        return stitch_options(
            [view.rgb for view in views],
            [str(index + 1) for index in range(len(views))],
            columns=self.config.columns,
            tile=self.tile_size(views),
        )

    @staticmethod
    def _values(target: str, views: Sequence[View], width: int, height: int) -> dict[str, Any]:
        return {
            "goal": goal_display_name(target),
            "num_views": len(views),
            "width": width,
            "height": height,
            "max_column": width - 1,
            "max_row": height - 1,
        }

    def detect(self, target: str, views: Sequence[View]) -> list[Detection]:
        return self.detect_with_record(target, views).detections

    def detect_with_record(self, target: str, views: Sequence[View]) -> DetectionRecord:
        """``detect``, returning the full record (also kept as :attr:`last_record`)."""
        if len(views) == 0:
            raise DetectorInputError(f"no views to look for {target!r} in")
        width, height = self.tile_size(views)
        prompt = self.build_prompt(target, views)
        image = self.stitch(views)
        exchange = ExchangeLog()
        system = self.config.system_prompt
        record = DetectionRecord(
            target=target, detections=[], replies=exchange.replies, errors=exchange.errors, usage=exchange.usage
        )
        try:
            reply = self.client.chat(prompt, [image], system=system)
            exchange.add(reply)
            parsed, problem = self._parse(reply.text, len(views), width, height, exchange, 1, self.client.redact)
            if parsed is None and self.config.reask:
                correction = render_template(
                    self._correction,
                    self.config.correction_template,
                    problem=problem,
                    **self._values(target, views, width, height),
                )
                reply = self.client.chat(prompt, [image], system=system, followups=[(reply.text, correction)])
                exchange.add(reply)
                parsed, _ = self._parse(reply.text, len(views), width, height, exchange, 2, self.client.redact)
        except VLMRequestError as exc:
            exchange.add_failure(exc)
            parsed = None
        if parsed is None:
            record.failed = True
            self.failures += 1
            logger.warning("VLM detector got no usable answer for %r: %s", target, "; ".join(exchange.errors))
        else:
            record.reason = self.client.redact(parsed.reason)
            if parsed.visible and parsed.view is not None and parsed.pixel is not None:
                record.detections = [self._to_detection(parsed, views[parsed.view], width, height)]
        self.last_record = record
        return record

    def confirm(self, target: str, views: Sequence[View]) -> bool:
        """The check before STOP (``core.protocols.ConfirmsTarget``): one yes/no question on the
        views now (the first, the forward camera, for the agent's stop check). No usable answer
        (bad reply, failed request) is a no: the agent explores on rather than stop on a doubt."""
        if len(views) == 0:
            raise DetectorInputError(f"no views to confirm {target!r} in")
        prompt = render_template(self._confirm, self.config.confirm_template, goal=goal_display_name(target))
        exchange = ExchangeLog()
        record = DetectionRecord(
            target=target, detections=[], replies=exchange.replies, errors=exchange.errors, usage=exchange.usage
        )
        answer = False
        try:
            reply = self.client.chat(prompt, [views[0].rgb], system=self.config.system_prompt)
            exchange.add(reply)
            answer, reason = parse_yes_no_reply(reply.text)
            record.reason = self.client.redact(reason)
        except ReplyParseError as exc:
            exchange.errors.append(f"confirm reply: {self.client.redact(exc.reason)}")
            record.failed = True
        except VLMRequestError as exc:
            exchange.add_failure(exc)
            record.failed = True
        if record.failed:
            self.failures += 1
            logger.warning("VLM detector could not confirm %r: %s", target, "; ".join(exchange.errors))
        self.last_record = record
        return answer

    @staticmethod
    def _parse(
        text: str, num_views: int, width: int, height: int, exchange: ExchangeLog, number: int, redact: Callable[[str], str]
    ) -> tuple[ParsedDetection | None, str]:
        """The parsed reply, or None and the problem (redacted, also recorded in ``exchange``)."""
        try:
            return parse_detection_reply(text, num_views, width, height), ""
        except ReplyParseError as exc:
            problem = redact(exc.reason)
            exchange.errors.append(f"reply {number}: {problem}")
            return None, problem

    @staticmethod
    def _to_detection(parsed: ParsedDetection, view: View, tile_w: int, tile_h: int) -> Detection:
        assert parsed.view is not None and parsed.pixel is not None
        u_tile, v_tile = parsed.pixel
        # Tile pixel -> the view's own pixel grid (they differ when views were resized to fit a tile).
        u = int(min(view.width - 1, max(0, (u_tile + 0.5) * view.width / tile_w)))
        v = int(min(view.height - 1, max(0, (v_tile + 0.5) * view.height / tile_h)))
        return Detection(view_index=parsed.view, pixel=(u, v))


# -- building from options (compose registry entry) --
def build_vlm_detector(options: Mapping[str, Any], ctx: BuildContext) -> VLMDetector:
    """The ``vlm`` detector: ``options`` are :class:`VLMDetectorConfig` and :class:`VLMConfig` fields."""
    return VLMDetector(vlm_component_config(VLMDetectorConfig, options))
