"""What keeps a dead or slow VLM endpoint from costing hours: a circuit breaker and wall-time budgets.

* :class:`CircuitBreaker`: after ``failures_to_open`` consecutive failed calls it opens, and calls are
  refused at once for ``cooldown_s``; then one call is let through (half-open): a success closes it,
  a failure opens it again for another cool-down.
* :class:`WallTimeBudget`: seconds that calls may spend in all; once spent, calls are refused.

The client (:class:`~imaginenav.vlm.client.VLMClient`) keeps its own budget (one client per episode:
run and eval build the agent, and its clients, per episode) and shares one :class:`EndpointGuard`
(the breaker and the run's budget) with every client of the process that calls the same endpoint
with the same settings (:func:`endpoint_guard`): a breaker opened in one episode stays open in the
next, and the run's budget spans its episodes. In an evaluation each worker process has its own.

Imports: the standard library only.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["CircuitBreaker", "WallTimeBudget", "EndpointGuard", "endpoint_guard", "reset_endpoint_guards"]


class CircuitBreaker:
    """Counts consecutive failed calls; open (refusing calls) for a cool-down after too many."""

    def __init__(self, failures_to_open: int | None, cooldown_s: float, *, clock: Callable[[], float] = time.monotonic) -> None:
        """``failures_to_open``: consecutive failures that open it (None: it never opens)."""
        self.failures_to_open = failures_to_open
        self.cooldown_s = float(cooldown_s)
        self.consecutive_failures = 0
        self.opened_at: float | None = None
        """``clock()`` when it last opened; None while closed."""
        self.times_opened = 0
        self._clock = clock
        self._lock = threading.Lock()

    def cooldown_left(self) -> float | None:
        """Seconds until calls may go again while open; None when a call may go now."""
        with self._lock:
            if self.opened_at is None:
                return None
            left = self.opened_at + self.cooldown_s - self._clock()
            return left if left > 0 else None  # past the cool-down: half-open, one trial call goes

    def record(self, ok: bool) -> None:
        """The outcome of a call that was sent."""
        with self._lock:
            if ok:
                self.consecutive_failures = 0
                self.opened_at = None
                return
            self.consecutive_failures += 1
            if self.failures_to_open is not None and self.consecutive_failures >= self.failures_to_open:
                self.opened_at = self._clock()
                self.times_opened += 1


class WallTimeBudget:
    """Seconds of wall time that calls may spend; None: no limit."""

    def __init__(self, limit_s: float | None) -> None:
        self.limit_s = limit_s
        self.spent_s = 0.0
        self._lock = threading.Lock()

    def remaining(self) -> float | None:
        """Seconds left (0 when spent); None without a limit."""
        with self._lock:
            return None if self.limit_s is None else max(0.0, self.limit_s - self.spent_s)

    def exhausted(self) -> bool:
        left = self.remaining()
        return left is not None and left <= 0

    def charge(self, seconds: float) -> None:
        with self._lock:
            self.spent_s += max(0.0, float(seconds))


@dataclass
class EndpointGuard:
    """What the clients of one endpoint share within a process: the breaker and the run's budget."""

    breaker: CircuitBreaker
    run_budget: WallTimeBudget
    clients: int = field(default=0)
    """Clients that took this guard (for tests and logs)."""


_GUARDS: dict[tuple, EndpointGuard] = {}
_GUARDS_LOCK = threading.Lock()


def endpoint_guard(
    base_url: str,
    model: str,
    *,
    failures_to_open: int | None,
    cooldown_s: float,
    run_budget_s: float | None,
) -> EndpointGuard:
    """The process's guard for calls to ``model`` at ``base_url`` with these settings (made once)."""
    key = (base_url, model, failures_to_open, float(cooldown_s), run_budget_s)
    with _GUARDS_LOCK:
        guard = _GUARDS.get(key)
        if guard is None:
            guard = _GUARDS[key] = EndpointGuard(CircuitBreaker(failures_to_open, cooldown_s), WallTimeBudget(run_budget_s))
        guard.clients += 1
        return guard


def reset_endpoint_guards() -> None:
    """Forget every endpoint's breaker and run budget (a new run in the same process; tests)."""
    with _GUARDS_LOCK:
        _GUARDS.clear()
