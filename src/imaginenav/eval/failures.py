"""Why an episode failed: one failure kind per result row (defined in docs/evaluation.md).

Kinds, tested in this order (the first that holds):

- ``success``: the episode succeeded.
- ``never_detected``: the agent's detector never fired (no ``target_seen`` event) in the episode;
  known only for agents that record events, with a detector.
- ``stop_away``: the agent called STOP away from every view point of the goal.
- ``stuck``: the steps ran out while stuck: of the last :data:`STUCK_WINDOW` positions, more than
  :data:`STUCK_SHARE` lie within :data:`STUCK_RADIUS_M` of a position the agent occupied at least
  :data:`STUCK_LAG` steps before that one (see :func:`stuck_share`).
- ``exploring``: the steps ran out otherwise.
- ``steps_out``: the steps ran out, and the trajectory is unknown (an env that does not give it).

Being trapped, beside the kinds (every method, FBE and random included, since it is defined in
steps): :func:`revisit_share` is the share of an episode's steps that end within
:data:`STUCK_RADIUS_M` of a position the agent occupied at least :data:`STUCK_LAG` steps before.

Imports numpy only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "FAILURE_KINDS",
    "STUCK_WINDOW",
    "STUCK_LAG",
    "STUCK_RADIUS_M",
    "STUCK_SHARE",
    "stuck_share",
    "revisit_share",
    "failure_kind",
]

FAILURE_KINDS: tuple[str, ...] = ("never_detected", "stop_away", "stuck", "exploring", "steps_out")
"""The kinds of failure, in the order they are tested (``success`` is not one)."""
STUCK_WINDOW = 100
"""Steps at the end of the episode the stuck rule looks at."""
STUCK_LAG = 30
"""A position counts as revisited when it is near one occupied at least this many steps earlier."""
STUCK_RADIUS_M = 1.0
"""How near (m, on the floor plane) counts as the same place."""
STUCK_SHARE = 0.5
"""Stuck when more than this share of the window's positions are revisits."""


def _revisited(positions: Sequence[Sequence[float]] | np.ndarray, lag: int, radius: float) -> np.ndarray:
    """Per position (the start is position 0, then one per step): whether it lies within ``radius``
    m (x, z) of some position at least ``lag`` steps earlier (none that early: not revisited)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.size == 0:
        return np.zeros(0, bool)
    xz = p[:, [0, 2]] if p.shape[1] >= 3 else p[:, :2]
    n = len(xz)
    near = np.sum((xz[:, None, :] - xz[None, :, :]) ** 2, axis=-1) < radius * radius
    t, s = np.arange(n)[:, None], np.arange(n)[None, :]
    return np.any(near & (s <= t - lag), axis=1)


def stuck_share(
    positions: Sequence[Sequence[float]] | np.ndarray,
    *,
    window: int = STUCK_WINDOW,
    lag: int = STUCK_LAG,
    radius: float = STUCK_RADIUS_M,
) -> float:
    """Share of the last ``window`` positions (the start is position 0, then one per step) that lie
    within ``radius`` m (x, z) of some position at least ``lag`` steps earlier; positions with no
    position that early count as not revisited. An empty trajectory gives 0."""
    revisited = _revisited(positions, lag, radius)
    if revisited.size == 0:
        return 0.0
    return float(revisited[max(0, len(revisited) - window) :].mean())


def revisit_share(
    positions: Sequence[Sequence[float]] | np.ndarray, *, lag: int = STUCK_LAG, radius: float = STUCK_RADIUS_M
) -> float:
    """Share of the episode's steps (positions 1..N-1; position 0 is the start) whose position lies
    within ``radius`` m (x, z) of a position at least ``lag`` steps earlier. No step gives 0."""
    revisited = _revisited(positions, lag, radius)
    return float(revisited[1:].mean()) if len(revisited) >= 2 else 0.0


def failure_kind(
    *,
    success: bool,
    called_stop: bool | None,
    target_detected: bool | None,
    positions: Sequence[Sequence[float]] | np.ndarray | None,
) -> str:
    """The episode's kind (``success`` or one of :data:`FAILURE_KINDS`; see the module docstring).
    ``called_stop``/``target_detected``/``positions``: None where unknown."""
    if success:
        return "success"
    if target_detected is False:
        return "never_detected"
    if called_stop:
        return "stop_away"
    if positions is None:
        return "steps_out"
    return "stuck" if stuck_share(positions) > STUCK_SHARE else "exploring"
