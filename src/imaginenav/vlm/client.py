"""A small client for OpenAI-compatible chat-completions servers with images.

It wraps the official ``openai`` SDK (imported lazily, the first time a request goes out) with what a
long evaluation needs: its own retry loop (exponential backoff with jitter on 429, timeouts,
connection errors and 5xx; no retry on other 4xx), an optional on-disk reply cache
(:class:`~imaginenav.vlm.cache.VLMCache`), per-client counters of calls, tokens and estimated cost,
and caps on calls and cost that raise :class:`VLMBudgetExceeded`.

Time is bounded three ways: a total deadline per call (``call_deadline_s``: attempts, reads and the
waits between them together, enforced on the socket by :mod:`imaginenav.vlm.deadline`), a circuit
breaker shared by the process's clients of one endpoint (``circuit_failures`` failed calls in a row
refuse calls for ``circuit_cooldown_s``), and wall-time budgets per client (one client per episode)
and per run (:mod:`imaginenav.vlm.guard`). A call refused by the breaker or a spent budget raises
:class:`VLMUnavailable` at once, without a request; the planner records it as a fallback.

The API key is read from the environment variable named by ``VLMConfig.api_key_env`` and handed only
to the SDK; it never appears in a repr, a log line or an error message (messages are redacted). What
the server sends is untrusted: reply text passes through the same redaction (:meth:`VLMClient.redact`)
as error bodies before anyone sees it, and so do the prompts, so that a server echoing the key
cannot get it into a record, a report or the log.

Example (a local server such as vLLM serving Qwen2-VL)::

    client = VLMClient(VLMConfig(base_url="http://localhost:8000/v1", model="Qwen/Qwen2-VL-7B-Instruct"))
    reply = client.chat("What room is this?", [rgb])
    print(reply.text, reply.usage, client.stats.cost_usd)
"""

from __future__ import annotations

import base64
import io
import logging
import math
import os
import random
import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from imaginenav.core.errors import InputError
from imaginenav.vlm.cache import CachedReply, VLMCache, cache_key
from imaginenav.vlm.deadline import CallDeadline, deadline_http_client
from imaginenav.vlm.guard import EndpointGuard, WallTimeBudget, endpoint_guard

__all__ = [
    "VLMConfig",
    "VLMReply",
    "VLMUsageStats",
    "ExchangeLog",
    "VLMClient",
    "VLMError",
    "VLMConfigError",
    "VLMRequestError",
    "VLMBudgetExceeded",
    "VLMUnavailable",
    "encode_image",
    "estimate_cost",
    "estimate_image_tokens",
    "load_prompt",
    "OPENAI_DEFAULT_BASE_URL",
    "KEY_PLACEHOLDER",
]

logger = logging.getLogger(__name__)

OPENAI_DEFAULT_BASE_URL = "https://api.openai.com/v1"
KEY_PLACEHOLDER = "EMPTY"
"""The key sent to a local server when the key's environment variable is not set."""

# gpt-4o-mini's published prices (USD per 1M tokens: 0.15 input, 0.60 output), per 1k here.
GPT_4O_MINI_INPUT_PER_1K = 0.00015
GPT_4O_MINI_OUTPUT_PER_1K = 0.0006

_SECRET_PATTERN = re.compile(r"\b(sk-[A-Za-z0-9_\-]{4})[A-Za-z0-9_\-]{8,}")


@dataclass
class VLMConfig:
    """Where and how to call the vision-language model."""

    base_url: str | None = None
    """OpenAI-compatible endpoint, e.g. ``"http://localhost:8000/v1"``; None: OpenAI's own API."""
    model: str = "gpt-4o-mini"
    """Model name sent with each request (the paper uses gpt-4o-mini)."""
    api_key_env: str = "OPENAI_API_KEY"
    """Name of the environment variable holding the API key (the key itself is never in config).
    For a local server (``base_url`` set) a missing variable is allowed and a placeholder is sent."""
    timeout_s: float = 30.0
    """Seconds one socket operation (connect, a read, a write) may wait before the attempt is
    abandoned (then retried); the whole call is bounded by ``call_deadline_s``."""
    call_deadline_s: float | None = 90.0
    """Most seconds one call may take in all: every attempt, read and wait between retries (a
    server trickling bytes cannot stretch it); None: only ``timeout_s`` per operation."""
    circuit_failures: int | None = 5
    """Consecutive failed calls to the endpoint after which calls are refused at once for
    ``circuit_cooldown_s`` (the planner falls back, reason "circuit open"); None: never."""
    circuit_cooldown_s: float = 60.0
    """Seconds the circuit stays open; then one call is tried, and a failure opens it again."""
    episode_time_budget_s: float | None = None
    """Wall time this client may spend in calls (run and eval build one per episode); once spent,
    calls are refused at once and decisions fall back (recorded); None: no limit."""
    run_time_budget_s: float | None = None
    """Wall time all of this process's clients of the endpoint may spend in calls (in eval: per
    worker process); once spent, calls are refused and decisions fall back; None: no limit."""
    max_retries: int = 3
    """Retries after the first attempt, on 429, timeouts, connection errors and 5xx."""
    backoff_base_s: float = 1.0
    """First retry waits about this long; each further retry doubles it (with jitter)."""
    backoff_max_s: float = 20.0
    """Longest wait between attempts (also caps a server's Retry-After)."""
    temperature: float = 0.0
    """Sampling temperature; 0 makes replies as repeatable as the server allows."""
    max_tokens: int = 512
    """Most tokens the model may generate per reply."""
    image_detail: str = "auto"
    """OpenAI's image ``detail``: "low", "high" or "auto"."""
    image_format: str = "png"
    """How images are encoded in the data URL: "png" (lossless) or "jpeg" (smaller)."""
    jpeg_quality: int = 90
    """JPEG quality when ``image_format`` is "jpeg"."""
    cache_dir: str | None = None
    """Folder of the reply cache; None: no cache. A hit costs nothing and is marked ``cached``."""
    price_per_1k_input_tokens: float = GPT_4O_MINI_INPUT_PER_1K
    """USD per 1000 prompt tokens, for the cost estimate (gpt-4o-mini's published price)."""
    price_per_1k_output_tokens: float = GPT_4O_MINI_OUTPUT_PER_1K
    """USD per 1000 completion tokens, for the cost estimate (gpt-4o-mini's published price)."""
    max_calls: int | None = None
    """Most requests this client may send to the server (cache hits are free); None: no cap."""
    max_cost_usd: float | None = None
    """Estimated spend after which requests are refused; None: no cap."""

    def __post_init__(self) -> None:
        if self.image_detail not in ("low", "high", "auto"):
            raise VLMConfigError(f"image_detail must be 'low', 'high' or 'auto', got {self.image_detail!r}")
        if self.image_format not in ("png", "jpeg"):
            raise VLMConfigError(f"image_format must be 'png' or 'jpeg', got {self.image_format!r}")
        if self.max_retries < 0:
            raise VLMConfigError(f"max_retries must be >= 0, got {self.max_retries}")
        if self.timeout_s <= 0:
            raise VLMConfigError(f"timeout_s must be positive, got {self.timeout_s}")
        for name in ("call_deadline_s", "episode_time_budget_s", "run_time_budget_s"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, (int, float)) and value > 0):
                raise VLMConfigError(f"{name} must be positive (or None for no limit), got {value!r}")
        if self.circuit_failures is not None and self.circuit_failures < 1:
            raise VLMConfigError(f"circuit_failures must be >= 1 (or None: never open), got {self.circuit_failures}")
        if self.circuit_cooldown_s < 0:
            raise VLMConfigError(f"circuit_cooldown_s must be >= 0, got {self.circuit_cooldown_s}")
        if self.max_tokens < 1:
            raise VLMConfigError(f"max_tokens must be >= 1, got {self.max_tokens}")
        if not self.api_key_env or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", self.api_key_env):
            # A key pasted here by mistake must not be echoed back in the error.
            raise VLMConfigError("api_key_env must be the NAME of an environment variable (like OPENAI_API_KEY), not a key")


class VLMError(RuntimeError):
    """Base of the client's errors."""


class VLMConfigError(VLMError, InputError, ValueError):
    """A configuration that cannot work (bad field, missing API key for OpenAI's API)."""


class VLMBudgetExceeded(VLMError):
    """The configured cap on calls or estimated cost is reached; no request was sent."""


class VLMRequestError(VLMError):
    """A request that failed for good (after its retries, or on an error not worth retrying)."""

    def __init__(self, message: str, *, kind: str, status_code: int | None = None, attempts: int = 1) -> None:
        super().__init__(message)
        self.kind = kind
        """"timeout", "connection", "rate_limit", "server", "client" or "malformed"; for
        :class:`VLMUnavailable` "circuit_open", "episode_time_budget" or "run_time_budget"."""
        self.status_code = status_code
        self.attempts = attempts


class VLMUnavailable(VLMRequestError):
    """A call refused before any request: the circuit is open, or a wall-time budget is spent."""

    REASONS = {
        "circuit_open": "circuit open",
        "episode_time_budget": "the episode's VLM time budget is spent",
        "run_time_budget": "the run's VLM time budget is spent",
    }

    def __init__(self, message: str, *, kind: str) -> None:
        super().__init__(message, kind=kind, attempts=0)

    @property
    def reason(self) -> str:
        """A short, stable reason for a decision record ("circuit open", ...)."""
        return self.REASONS.get(self.kind, self.kind)


@dataclass
class VLMReply:
    """One answer from the model."""

    text: str
    """The reply's message content ("" when the server sent none)."""
    usage: dict[str, int] = field(default_factory=dict)
    """``prompt_tokens``, ``completion_tokens``, ``total_tokens`` as the server reported them."""
    cached: bool = False
    """True when the reply came from the cache (no request, no cost)."""
    latency_s: float = 0.0
    """Wall time of the call, retries and waits included."""
    attempts: int = 0
    """Requests sent for this reply (0 for a cache hit)."""
    model: str = ""
    cost_usd: float = 0.0
    """Estimated cost of this reply (0 for a cache hit)."""


@dataclass
class VLMUsageStats:
    """Running totals of one client."""

    calls: int = 0
    """Replies obtained from the server."""
    cached_calls: int = 0
    """Replies served from the cache."""
    failed_calls: int = 0
    """Calls that ended in :class:`VLMRequestError` after sending."""
    refused_calls: int = 0
    """Calls refused without a request (:class:`VLMUnavailable`: circuit open, budget spent)."""
    attempts: int = 0
    """HTTP requests sent, retries included."""
    prompt_tokens: int = 0
    completion_tokens: int = 0
    total_tokens: int = 0
    cost_usd: float = 0.0
    """Estimated spend from the reported token usage and the configured prices."""
    latency_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class ExchangeLog:
    """What a planner or detector collected while asking: raw replies, problems and summed usage."""

    replies: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    usage: dict[str, Any] = field(
        default_factory=lambda: {
            "calls": 0,
            "api_calls": 0,
            "cached_calls": 0,
            "attempts": 0,
            "prompt_tokens": 0,
            "completion_tokens": 0,
            "total_tokens": 0,
            "cost_usd": 0.0,
            "latency_s": 0.0,
        }
    )

    def add(self, reply: VLMReply) -> None:
        self.replies.append(reply.text)
        usage = self.usage
        usage["calls"] += 1
        usage["cached_calls" if reply.cached else "api_calls"] += 1
        usage["attempts"] += reply.attempts
        for key in ("prompt_tokens", "completion_tokens", "total_tokens"):
            usage[key] += int(reply.usage.get(key, 0))
        usage["cost_usd"] += reply.cost_usd
        usage["latency_s"] += reply.latency_s

    def add_failure(self, error: VLMRequestError) -> None:
        self.errors.append(str(error))
        if isinstance(error, VLMUnavailable):  # Refused before sending: no call was made.
            return
        self.usage["calls"] += 1
        self.usage["api_calls"] += 1
        self.usage["attempts"] += error.attempts


def load_prompt(name: str) -> str:
    """A prompt template: one shipped in ``imaginenav/prompts/`` by bare name, else a path to a file."""
    shipped_dir = resources.files("imaginenav").joinpath("prompts")
    if Path(name).name == name and shipped_dir.joinpath(name).is_file():
        return shipped_dir.joinpath(name).read_text(encoding="utf-8")
    candidate = Path(name).expanduser()
    if candidate.is_file():
        return candidate.read_text(encoding="utf-8")
    shipped = sorted(entry.name for entry in shipped_dir.iterdir() if entry.name.endswith(".txt"))
    raise FileNotFoundError(f"prompt {name!r} is neither a file nor one of the shipped prompts {shipped}")


def _as_rgb_array(image: np.ndarray | Image.Image, index: int) -> np.ndarray:
    if isinstance(image, Image.Image):
        return np.asarray(image.convert("RGB"), dtype=np.uint8)
    array = np.asarray(image)
    if array.ndim == 2:
        array = np.repeat(array[:, :, None], 3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4) or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"image {index} has shape {array.shape}; expected (H, W, 3) uint8")
    if array.dtype != np.uint8:
        raise ValueError(f"image {index} has dtype {array.dtype}; expected uint8")
    return np.ascontiguousarray(array[:, :, :3])


def encode_image(image: np.ndarray | Image.Image, image_format: str = "png", jpeg_quality: int = 90) -> str:
    """A ``data:image/...;base64,`` URL of ``image`` (an (H, W, 3) uint8 array or a PIL image)."""
    array = _as_rgb_array(image, 0)
    buffer = io.BytesIO()
    if image_format == "png":
        Image.fromarray(array, mode="RGB").save(buffer, format="PNG")
        mime = "image/png"
    elif image_format == "jpeg":
        Image.fromarray(array, mode="RGB").save(buffer, format="JPEG", quality=int(jpeg_quality))
        mime = "image/jpeg"
    else:
        raise ValueError(f"image_format must be 'png' or 'jpeg', got {image_format!r}")
    return f"data:{mime};base64,{base64.b64encode(buffer.getvalue()).decode('ascii')}"


def estimate_image_tokens(width: int, height: int, *, detail: str = "auto", model: str = "gpt-4o-mini") -> int:
    """Prompt tokens OpenAI bills for one image (the published tile formula; an estimate).

    "low" is a flat base; "high" (and "auto", counted as high to stay on the safe side) fits the image
    in 2048x2048, shrinks its short side to 768, and adds a cost per 512-pixel tile. gpt-4o-mini
    bills 2833 base + 5667 per tile (its image price matches gpt-4o's 85 + 170 per tile).
    """
    base, per_tile = (2833, 5667) if "mini" in model else (85, 170)
    if detail == "low":
        return base
    w, h = float(width), float(height)
    scale = min(1.0, 2048.0 / max(w, h))
    w, h = w * scale, h * scale
    scale = min(1.0, 768.0 / min(w, h))
    w, h = w * scale, h * scale
    return base + per_tile * math.ceil(w / 512.0) * math.ceil(h / 512.0)


def estimate_cost(
    num_calls: int,
    prompt_tokens_per_call: int,
    completion_tokens_per_call: int = 100,
    *,
    config: VLMConfig | None = None,
) -> float:
    """Estimated USD of ``num_calls`` requests at the config's prices (gpt-4o-mini's by default).

    For a dry run: ``prompt_tokens_per_call`` should include the image tokens
    (:func:`estimate_image_tokens`) plus the prompt text (about 4 characters per token).
    """
    config = config or VLMConfig()
    per_call = (
        prompt_tokens_per_call * config.price_per_1k_input_tokens + completion_tokens_per_call * config.price_per_1k_output_tokens
    ) / 1000.0
    return float(num_calls) * per_call


class VLMClient:
    """Chat with an OpenAI-compatible vision-language model; see the module docstring."""

    def __init__(
        self,
        config: VLMConfig | None = None,
        *,
        cache: VLMCache | None = None,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.config = config or VLMConfig()
        self.cache = cache if cache is not None else (VLMCache(self.config.cache_dir) if self.config.cache_dir else None)
        self.stats = VLMUsageStats()
        self._sleep = sleep
        self._rng = random.Random()
        self._lock = threading.Lock()
        self._sdk_client: Any = None
        self._secret: str | None = os.environ.get(self.config.api_key_env) or None
        if self._secret is None and self.config.base_url is None and self.cache is None:
            raise VLMConfigError(self._missing_key_message())
        self._deadline = CallDeadline()
        self.episode_budget = WallTimeBudget(self.config.episode_time_budget_s)
        """Wall time this client's calls may still spend (``episode_time_budget_s``)."""
        self.guard: EndpointGuard = endpoint_guard(
            self.base_url,
            self.config.model,
            failures_to_open=self.config.circuit_failures,
            cooldown_s=self.config.circuit_cooldown_s,
            run_budget_s=self.config.run_time_budget_s,
        )
        """The circuit breaker and run budget shared with the process's other clients of this endpoint."""

    def __repr__(self) -> str:
        return (
            f"VLMClient(model={self.config.model!r}, base_url={self.base_url!r}, "
            f"key_env={self.config.api_key_env!r}, calls={self.stats.calls}, cached={self.stats.cached_calls}, "
            f"cost_usd={self.stats.cost_usd:.4f})"
        )

    __str__ = __repr__

    @property
    def base_url(self) -> str:
        return self.config.base_url or OPENAI_DEFAULT_BASE_URL

    def _missing_key_message(self) -> str:
        return (
            f"environment variable {self.config.api_key_env} is not set; OpenAI's API needs a key "
            f"(or set base_url to a local OpenAI-compatible server)"
        )

    def redact(self, text: str) -> str:
        """``text`` with the API key (and anything shaped like an OpenAI key) masked."""
        if self._secret and len(self._secret) >= 4:
            text = text.replace(self._secret, "***")
        return _SECRET_PATTERN.sub(r"\1***", text)

    def _sdk(self) -> Any:
        if self._sdk_client is None:
            if self._secret is None and self.config.base_url is None:
                raise VLMConfigError(self._missing_key_message())
            import openai  # Lazy: importing the SDK is slow and only needed once a request goes out.

            self._sdk_client = openai.OpenAI(
                base_url=self.base_url,
                api_key=self._secret or KEY_PLACEHOLDER,
                timeout=self.config.timeout_s,
                max_retries=0,  # Our own loop retries, with our backoff and our counters.
                http_client=deadline_http_client(self._deadline, self.config.timeout_s),
            )
        return self._sdk_client

    def _check_budget(self) -> None:
        config = self.config
        sent = self.stats.calls + self.stats.failed_calls
        if config.max_calls is not None and sent >= config.max_calls:
            raise VLMBudgetExceeded(f"VLM call cap reached: {sent} calls made, max_calls={config.max_calls}")
        if config.max_cost_usd is not None and self.stats.cost_usd >= config.max_cost_usd:
            raise VLMBudgetExceeded(
                f"VLM cost cap reached: estimated ${self.stats.cost_usd:.4f} spent, max_cost_usd={config.max_cost_usd}"
            )

    def cost_of(self, usage: dict[str, int]) -> float:
        return (
            usage.get("prompt_tokens", 0) * self.config.price_per_1k_input_tokens
            + usage.get("completion_tokens", 0) * self.config.price_per_1k_output_tokens
        ) / 1000.0

    def estimate_cost(self, num_calls: int, prompt_tokens_per_call: int, completion_tokens_per_call: int = 100) -> float:
        """:func:`estimate_cost` at this client's prices."""
        return estimate_cost(num_calls, prompt_tokens_per_call, completion_tokens_per_call, config=self.config)

    def chat(
        self,
        prompt: str,
        images: Sequence[np.ndarray | Image.Image] = (),
        *,
        system: str | None = None,
        followups: Sequence[tuple[str, str]] = (),
    ) -> VLMReply:
        """Send ``prompt`` with ``images`` (one user turn) and return the reply.

        ``followups`` are ``(assistant_reply, user_message)`` pairs appended after the first turn (a
        re-ask shows the model its own answer and a correction). Raises :class:`VLMRequestError` when
        the request fails for good (:class:`VLMUnavailable` when it was refused without a request:
        circuit open, time budget spent), :class:`VLMBudgetExceeded` when a cap is reached. The
        reply's text is redacted (:meth:`redact`), and so are the texts sent.
        """
        config = self.config
        start = time.perf_counter()
        arrays = [_as_rgb_array(image, index) for index, image in enumerate(images)]
        prompt = self.redact(prompt)
        system = self.redact(system) if system else system
        followups = [(self.redact(assistant), self.redact(user)) for assistant, user in followups]
        texts = [prompt] + [text for pair in followups for text in pair]
        key = None
        if self.cache is not None:
            key = cache_key(
                model=config.model,
                system=system,
                messages=texts,
                images=arrays,
                temperature=config.temperature,
                max_tokens=config.max_tokens,
                detail=config.image_detail,
                image_format=config.image_format,
            )
            stored = self.cache.get(key)
            if stored is not None:
                latency = time.perf_counter() - start
                with self._lock:
                    self.stats.cached_calls += 1
                logger.debug("VLM cache hit %s (model %s)", key[:12], config.model)
                return VLMReply(
                    text=self.redact(stored.text),
                    usage=dict(stored.usage),
                    cached=True,
                    latency_s=latency,
                    attempts=0,
                    model=stored.model or config.model,
                    cost_usd=0.0,
                )
        with self._lock:
            self._check_budget()
        self._refuse_if_unavailable()
        sdk = self._sdk()
        messages = self._messages(prompt, arrays, system, followups)
        deadline = self._call_deadline()  # From now: importing the SDK and encoding images are not the server's time.
        sent = time.monotonic()
        try:
            text, usage, attempts = self._send_with_retries(sdk, messages, deadline)
        except VLMRequestError:
            self.guard.breaker.record(ok=False)
            raise
        else:
            self.guard.breaker.record(ok=True)
        finally:
            elapsed = time.monotonic() - sent
            self.episode_budget.charge(elapsed)
            self.guard.run_budget.charge(elapsed)
        latency = time.perf_counter() - start
        cost = self.cost_of(usage)
        with self._lock:
            stats = self.stats
            stats.calls += 1
            stats.attempts += attempts
            stats.prompt_tokens += usage["prompt_tokens"]
            stats.completion_tokens += usage["completion_tokens"]
            stats.total_tokens += usage["total_tokens"]
            stats.cost_usd += cost
            stats.latency_s += latency
        logger.debug(
            "VLM %s replied in %.2f s after %d attempt(s): %d prompt + %d completion tokens (~$%.5f)",
            config.model,
            latency,
            attempts,
            usage["prompt_tokens"],
            usage["completion_tokens"],
            cost,
        )
        if self.cache is not None and key is not None:
            try:
                self.cache.put(key, CachedReply(text=text, usage=usage, model=config.model))
            except OSError as exc:  # A full disk must not lose the answer we paid for.
                logger.warning("could not write VLM cache entry %s: %s", key[:12], exc)
        return VLMReply(
            text=text,
            usage=usage,
            cached=False,
            latency_s=latency,
            attempts=attempts,
            model=config.model,
            cost_usd=cost,
        )

    def _refuse_if_unavailable(self) -> None:
        """:class:`VLMUnavailable` when the circuit is open or a time budget is spent."""
        config = self.config
        refusal: VLMUnavailable | None = None
        cooldown = self.guard.breaker.cooldown_left()
        if cooldown is not None:
            refusal = VLMUnavailable(
                f"VLM call not sent: circuit open after {self.guard.breaker.consecutive_failures} failed calls in a row "
                f"to {self.base_url}; calls resume in {cooldown:.0f} s",
                kind="circuit_open",
            )
        elif self.episode_budget.exhausted():
            refusal = VLMUnavailable(
                f"VLM call not sent: this episode's VLM time budget of {config.episode_time_budget_s} s is spent",
                kind="episode_time_budget",
            )
        elif self.guard.run_budget.exhausted():
            refusal = VLMUnavailable(
                f"VLM call not sent: the run's VLM time budget of {config.run_time_budget_s} s is spent",
                kind="run_time_budget",
            )
        if refusal is not None:
            with self._lock:
                self.stats.refused_calls += 1
            logger.debug("%s", refusal)
            raise refusal

    def _call_deadline(self) -> float | None:
        """The ``time.monotonic()`` deadline of a call sent now: the call deadline, cut to the budgets left."""
        config = self.config
        limits = [
            left
            for left in (config.call_deadline_s, self.episode_budget.remaining(), self.guard.run_budget.remaining())
            if left is not None
        ]
        return time.monotonic() + min(limits) if limits else None

    def _messages(
        self, prompt: str, arrays: Sequence[np.ndarray], system: str | None, followups: Sequence[tuple[str, str]]
    ) -> list[dict[str, Any]]:
        config = self.config
        content: list[dict[str, Any]] = [{"type": "text", "text": prompt}]
        for array in arrays:
            url = encode_image(array, config.image_format, config.jpeg_quality)
            content.append({"type": "image_url", "image_url": {"url": url, "detail": config.image_detail}})
        messages: list[dict[str, Any]] = []
        if system:
            messages.append({"role": "system", "content": system})
        messages.append({"role": "user", "content": content})
        for assistant_text, user_text in followups:
            messages.append({"role": "assistant", "content": assistant_text})
            messages.append({"role": "user", "content": user_text})
        return messages

    def _send_with_retries(
        self, sdk: Any, messages: list[dict[str, Any]], deadline: float | None
    ) -> tuple[str, dict[str, int], int]:
        import openai

        config = self.config
        total_attempts = config.max_retries + 1
        failure: VLMRequestError | None = None
        for attempt in range(1, total_attempts + 1):
            try:
                with self._deadline.until(deadline):
                    response = sdk.chat.completions.create(
                        model=config.model,
                        messages=messages,
                        temperature=config.temperature,
                        max_tokens=config.max_tokens,
                    )
                return (*self._read_response(response, attempt), attempt)
            except VLMRequestError as exc:
                failure = exc
            except (ValueError, TypeError, KeyError, AttributeError) as exc:
                # A 200 whose body is not a chat completion (a proxy's HTML page): the SDK fails to decode it.
                message = self.redact(f"{type(exc).__name__}: {exc}")
                failure = VLMRequestError(
                    f"VLM request failed: malformed response: {message}", kind="malformed", attempts=attempt
                )
            except openai.APIError as exc:
                kind, status, retryable, retry_after = _classify(exc)
                message = self.redact(f"{type(exc).__name__}: {exc}")
                may_retry = retryable and attempt < total_attempts
                delay = self._backoff(attempt, retry_after) if may_retry else 0.0
                # A retry that would start after the call's deadline is not made.
                out_of_time = deadline is not None and time.monotonic() + delay >= deadline
                if may_retry and not out_of_time:
                    logger.warning(
                        "VLM request failed (%s%s), retry %d/%d in %.2f s",
                        kind,
                        f", HTTP {status}" if status else "",
                        attempt,
                        config.max_retries,
                        delay,
                    )
                    self._sleep(delay)
                    continue
                status_text = f" (HTTP {status})" if status else ""
                deadline_text = " (no time left before the call's deadline)" if may_retry else ""
                failure = VLMRequestError(
                    f"VLM request failed after {attempt} attempt(s): {kind}{status_text}{deadline_text}: {message}",
                    kind=kind,
                    status_code=status,
                    attempts=attempt,
                )
            break
        assert failure is not None, "the retry loop returns, retries or records a failure"
        failure.__cause__ = failure.__context__ = None
        with self._lock:
            self.stats.failed_calls += 1
            self.stats.attempts += failure.attempts
        logger.warning("VLM request to %s failed for good: %s", self.base_url, failure)
        # Raised outside the except blocks: the SDK's exception (which may quote the server's echo of
        # the key, or carry request headers) is neither the cause nor the context of ours.
        raise failure

    def _backoff(self, attempt: int, retry_after: float | None) -> float:
        config = self.config
        nominal = min(config.backoff_max_s, config.backoff_base_s * (2.0 ** (attempt - 1)))
        # "Equal jitter": at least half the nominal wait, so concurrent clients spread out but still back off.
        delay = nominal / 2.0 + self._rng.uniform(0.0, nominal / 2.0)
        if retry_after is not None:
            delay = max(delay, min(retry_after, config.backoff_max_s))
        return delay

    def _read_response(self, response: Any, attempts: int) -> tuple[str, dict[str, int]]:
        try:
            choices = response.choices
            if not choices:
                raise VLMRequestError("server returned no choices", kind="malformed", attempts=attempts)
            message = choices[0].message
            text = message.content if message is not None else None
            if text is None:
                refusal = getattr(message, "refusal", None)
                logger.warning("VLM reply has no content%s", f" (refusal: {self.redact(str(refusal))})" if refusal else "")
                text = ""
            raw_usage = getattr(response, "usage", None)
            usage = {
                "prompt_tokens": int(getattr(raw_usage, "prompt_tokens", 0) or 0),
                "completion_tokens": int(getattr(raw_usage, "completion_tokens", 0) or 0),
            }
            usage["total_tokens"] = int(getattr(raw_usage, "total_tokens", 0) or 0) or (
                usage["prompt_tokens"] + usage["completion_tokens"]
            )
        except VLMRequestError:
            raise
        except (AttributeError, TypeError, ValueError, IndexError) as exc:
            raise VLMRequestError(
                self.redact(f"malformed response from server: {type(exc).__name__}: {exc}"),
                kind="malformed",
                attempts=attempts,
            ) from None
        return self.redact(str(text)), usage

    def probe(self, timeout_s: float = 10.0) -> None:
        """Ask the endpoint for its model list once (``GET /models``: free, nothing generated).

        Returns when the server answers (a 404 counts: some servers do not list models); raises
        :class:`VLMRequestError` (kind "connection", "timeout", "server", or "client" for 401/403)
        when it cannot be used. No retries, no cache, no breaker: a run asks this once first.
        """
        import openai

        sdk = self._sdk()
        try:
            with self._deadline.until(time.monotonic() + timeout_s):
                sdk.with_options(timeout=timeout_s).models.list()
        except openai.APIError as exc:
            kind, status, _, _ = _classify(exc)
            if status == 404:
                return
            status_text = f" (HTTP {status})" if status else ""
            message = self.redact(f"{type(exc).__name__}: {exc}")
            failure = VLMRequestError(f"{kind}{status_text}: {message}", kind=kind, status_code=status)
        else:
            return
        raise failure


def _classify(exc: Exception) -> tuple[str, int | None, bool, float | None]:
    """(kind, HTTP status, retryable, Retry-After seconds) of an SDK exception."""
    import openai

    if isinstance(exc, openai.APITimeoutError):  # Subclass of APIConnectionError: test it first.
        return "timeout", None, True, None
    if isinstance(exc, openai.APIConnectionError):
        return "connection", None, True, None
    status = getattr(exc, "status_code", None)
    if isinstance(exc, openai.RateLimitError) or status == 429:
        return "rate_limit", status, True, _retry_after(exc)
    if isinstance(exc, openai.InternalServerError) or (isinstance(status, int) and status >= 500):
        return "server", status, True, None
    if isinstance(status, int):
        return "client", status, False, None
    return "malformed", None, False, None


def _retry_after(exc: Exception) -> float | None:
    response = getattr(exc, "response", None)
    headers = getattr(response, "headers", None)
    if headers is None:
        return None
    value = headers.get("retry-after")
    try:
        seconds = float(value) if value is not None else None
    except (TypeError, ValueError):
        return None
    return seconds if seconds is not None and math.isfinite(seconds) and seconds >= 0 else None
