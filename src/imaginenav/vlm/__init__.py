"""Talking to vision-language models: an OpenAI-compatible client, its reply cache, robust JSON
parsing of replies, and the stitched option image the planner and detector send.

The ``openai`` SDK is imported only when a request is sent.
"""

from imaginenav.vlm.cache import CachedReply, VLMCache, cache_key
from imaginenav.vlm.client import (
    ExchangeLog,
    VLMBudgetExceeded,
    VLMClient,
    VLMConfig,
    VLMConfigError,
    VLMError,
    VLMReply,
    VLMRequestError,
    VLMUsageStats,
    encode_image,
    estimate_cost,
    estimate_image_tokens,
    load_prompt,
)
from imaginenav.vlm.parsing import (
    ParsedChoice,
    ParsedDetection,
    ReplyParseError,
    extract_json_object,
    parse_choice_reply,
    parse_detection_reply,
)
from imaginenav.vlm.stitch import StitchError, format_pose_label, stitch_options

__all__ = [
    "CachedReply",
    "VLMCache",
    "cache_key",
    "ExchangeLog",
    "VLMBudgetExceeded",
    "VLMClient",
    "VLMConfig",
    "VLMConfigError",
    "VLMError",
    "VLMReply",
    "VLMRequestError",
    "VLMUsageStats",
    "encode_image",
    "estimate_cost",
    "estimate_image_tokens",
    "load_prompt",
    "ParsedChoice",
    "ParsedDetection",
    "ReplyParseError",
    "extract_json_object",
    "parse_choice_reply",
    "parse_detection_reply",
    "StitchError",
    "format_pose_label",
    "stitch_options",
]
