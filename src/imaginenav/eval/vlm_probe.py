"""Before an evaluation that calls a VLM: ask each endpoint once whether it is up.

An evaluation against a dead endpoint would otherwise run to the end and look like a normal VLM row,
every decision a fallback. :func:`probe_vlm_endpoints` asks each distinct endpoint of the methods'
``vlm`` components for its model list (``VLMClient.probe``: free, nothing generated) and raises
:class:`VLMEndpointDownError` (an ``InputError``: one line, exit 2) when one cannot be used.
``imaginenav eval --no-vlm-probe`` skips it (a run served from the reply cache needs no endpoint).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from typing import Any

from imaginenav.core.errors import InputError
from imaginenav.eval.methods import MethodConfig
from imaginenav.vlm.client import VLMClient, VLMConfig, VLMConfigError, VLMRequestError

logger = logging.getLogger(__name__)

__all__ = ["VLMEndpointDownError", "vlm_configs", "probe_vlm_endpoints", "PROBE_TIMEOUT_S"]

PROBE_TIMEOUT_S = 10.0
"""Seconds the probe waits for an endpoint in all."""

VLM_KINDS = ("planner", "detector")
"""Component kinds whose ``vlm`` implementation calls an endpoint."""


class VLMEndpointDownError(InputError):
    """A VLM endpoint the evaluation needs does not answer (or refuses the key)."""


def vlm_configs(methods: Mapping[str, MethodConfig]) -> dict[tuple[str, str, str], VLMConfig]:
    """The client config of every ``vlm`` component of ``methods``, one per (base URL, model, key variable)."""
    names = {f.name for f in dataclasses.fields(VLMConfig)}
    out: dict[tuple[str, str, str], VLMConfig] = {}
    for method in methods.values():
        for kind in VLM_KINDS:
            if getattr(method, kind) != "vlm":
                continue
            options: dict[str, Any] = getattr(method, f"{kind}_options") or {}
            config = VLMConfig(**{k: v for k, v in options.items() if k in names})
            out.setdefault((config.base_url or "", config.model, config.api_key_env), config)
    return out


def probe_vlm_endpoints(methods: Mapping[str, MethodConfig], timeout_s: float = PROBE_TIMEOUT_S) -> int:
    """Probe each endpoint of ``methods`` once; returns how many were probed.

    Raises :class:`VLMEndpointDownError` naming the first that is down, and what to do."""
    configs = vlm_configs(methods)
    for config in configs.values():
        try:
            client = VLMClient(dataclasses.replace(config, cache_dir=None))
            client.probe(timeout_s)
        except (VLMRequestError, VLMConfigError) as exc:
            where = config.base_url or "OpenAI's API"
            raise VLMEndpointDownError(
                f"the VLM endpoint {where} (model {config.model}) cannot be used: {exc}; start it or fix "
                f"--vlm-base-url / --vlm-api-key-env, or pass --no-vlm-probe to run anyway (a run from the reply cache)"
            ) from None
        logger.info("VLM endpoint %s is up", client.base_url)
    return len(configs)
