"""The circuit breaker and wall-time budgets (``imaginenav.vlm.guard``)."""

from __future__ import annotations

import pytest

from imaginenav.vlm.guard import CircuitBreaker, WallTimeBudget, endpoint_guard, reset_endpoint_guards


def test_breaker_opens_after_consecutive_failures_cools_down_and_half_opens():
    now = [0.0]
    breaker = CircuitBreaker(3, 10.0, clock=lambda: now[0])
    for ok in (False, False, True, False, False):  # a success resets the count
        breaker.record(ok)
    assert breaker.cooldown_left() is None and breaker.consecutive_failures == 2
    breaker.record(False)
    assert breaker.cooldown_left() == pytest.approx(10.0) and breaker.times_opened == 1
    now[0] = 9.0
    assert breaker.cooldown_left() == pytest.approx(1.0)
    now[0] = 10.5
    assert breaker.cooldown_left() is None  # half-open: one trial call may go
    breaker.record(False)  # ... it failed: open again at once, for a whole cool-down
    assert breaker.cooldown_left() == pytest.approx(10.0) and breaker.times_opened == 2
    now[0] = 21.0
    breaker.record(True)  # a trial that succeeds closes it
    assert breaker.cooldown_left() is None and breaker.consecutive_failures == 0 and breaker.opened_at is None


def test_breaker_without_a_threshold_never_opens():
    breaker = CircuitBreaker(None, 10.0)
    for _ in range(100):
        breaker.record(False)
    assert breaker.cooldown_left() is None


def test_budget_counts_down_and_is_exhausted_when_spent():
    budget = WallTimeBudget(2.0)
    budget.charge(0.5)
    budget.charge(-3.0)  # nothing negative is refunded
    assert budget.remaining() == pytest.approx(1.5) and not budget.exhausted()
    budget.charge(2.0)
    assert budget.remaining() == 0.0 and budget.exhausted()
    unlimited = WallTimeBudget(None)
    unlimited.charge(1e9)
    assert unlimited.remaining() is None and not unlimited.exhausted()


def test_clients_of_one_endpoint_with_one_setting_share_a_guard_until_reset():
    reset_endpoint_guards()
    settings = dict(failures_to_open=5, cooldown_s=60.0, run_budget_s=None)
    first = endpoint_guard("http://a/v1", "m", **settings)
    assert endpoint_guard("http://a/v1", "m", **settings) is first and first.clients == 2
    assert endpoint_guard("http://b/v1", "m", **settings) is not first
    assert endpoint_guard("http://a/v1", "other", **settings) is not first
    assert endpoint_guard("http://a/v1", "m", failures_to_open=2, cooldown_s=60.0, run_budget_s=None) is not first
    reset_endpoint_guards()
    assert endpoint_guard("http://a/v1", "m", **settings) is not first
