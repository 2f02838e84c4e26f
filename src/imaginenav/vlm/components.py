"""What the VLM-backed components (the planner, the detector) share: prompt templates, the goal
as words, and their config from flat ``--<kind>-opt`` options.

Imports: ``core`` and this package.
"""

from __future__ import annotations

import dataclasses
import string
from collections.abc import Mapping
from typing import Any

from imaginenav.core.build import config_of
from imaginenav.core.errors import InputError
from imaginenav.vlm.client import VLMConfig

__all__ = ["PromptTemplateError", "goal_display_name", "render_template", "vlm_component_config"]


class PromptTemplateError(InputError, ValueError):
    """A prompt template with a placeholder the planner does not fill."""


def goal_display_name(target: str) -> str:
    """A category id as words for the prompt: ``"tv_monitor"`` -> ``"tv monitor"``."""
    return " ".join(target.replace("_", " ").split())


def render_template(template: str, name: str, **values: Any) -> str:
    """Fill ``$placeholders`` (string.Template: the JSON braces in a prompt need no escaping)."""
    try:
        return string.Template(template).substitute(values)
    except KeyError as exc:
        raise PromptTemplateError(f"prompt template {name!r} uses ${exc.args[0]}, which is not one of {sorted(values)}") from None
    except ValueError as exc:
        raise PromptTemplateError(f"prompt template {name!r} is malformed ({exc}); write a literal $ as $$") from None


def vlm_component_config(config_cls: type[Any], options: Mapping[str, Any]) -> Any:
    """``config_cls(vlm=VLMConfig(...), ...)`` from flat options: the component's own fields, the
    rest for the client (``model``, ``base_url``, ...)."""
    own_fields = {f.name for f in dataclasses.fields(config_cls)} - {"vlm"}
    own = {k: v for k, v in options.items() if k in own_fields}
    client = {k: v for k, v in options.items() if k not in own_fields}
    return config_cls(vlm=config_of(VLMConfig, client), **own)
