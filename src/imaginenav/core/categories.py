"""Goal category names, matched the one way every component matches them.

``"TV monitor"``, ``"tv-monitor"`` and ``"tv_monitor"`` name one category; a target is turned into
its id in an env's category table here, by the semantic planner and the ground-truth detector alike.

Imports: ``core`` only.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

from imaginenav.core.errors import PlannerInputError

__all__ = ["SemanticsRequiredError", "UnknownTargetError", "normalize_category", "resolve_category_id"]


class SemanticsRequiredError(PlannerInputError):
    """An option view has no category channel, which the semantic planner reads."""


class UnknownTargetError(PlannerInputError):
    """The target name is not in the category table, or there is no table."""


def normalize_category(name: str) -> str:
    """'TV monitor', 'tv-monitor' and 'tv_monitor' are one name: lowercase, words joined by '_'."""
    return re.sub(r"[\s\-]+", "_", str(name).strip().lower())


def resolve_category_id(target: str, table: Mapping[str, int] | None, who: str) -> int:
    """The id of ``target`` in ``table`` (names compared normalised), or a clear error."""
    if table is None:
        raise UnknownTargetError(
            f"{who} has no category table: pass one at construction or call set_category_table(env.category_table)"
        )
    normalized = {normalize_category(k): int(v) for k, v in table.items()}
    key = normalize_category(target)
    if key not in normalized:
        known = ", ".join(sorted(normalized))
        raise UnknownTargetError(f"target {target!r} is not in the category table (known: {known})")
    return normalized[key]
