"""Failure kinds on synthetic trajectories (docs/evaluation.md)."""

from __future__ import annotations

import numpy as np

from imaginenav.eval.failures import STUCK_LAG, STUCK_SHARE, failure_kind, revisit_share, stuck_share


def _line(n: int, step: float = 0.25) -> np.ndarray:
    """A straight walk along x, one position per step (y = 0)."""
    return np.stack([np.arange(n) * step, np.zeros(n), np.zeros(n)], axis=1)


def _circle(n: int, radius: float = 0.4) -> np.ndarray:
    """Going round a small circle: every position is near earlier ones."""
    a = np.arange(n) * 0.3
    return np.stack([radius * np.cos(a), np.zeros(n), radius * np.sin(a)], axis=1)


def test_walking_on_is_not_stuck_and_circling_is():
    assert stuck_share(_line(500)) == 0.0
    assert stuck_share(_circle(500)) == 1.0
    assert stuck_share(np.zeros((0, 3))) == 0.0


def test_only_positions_at_least_the_lag_earlier_count():
    # Standing still for 20 steps after walking: the nearby positions are under 30 steps old.
    walk = _line(200, step=2.0)  # strides longer than the 1 m radius: only the standing counts
    still = np.repeat(walk[-1:], 20, axis=0)
    assert stuck_share(np.concatenate([walk, still])) == 0.0
    # Standing still for 80 steps where the walk ended: the k-th still step (from 0) revisits once the
    # walk's last position, the same spot, is 30 steps back, k >= 29: 51 of the last 100 positions.
    still = np.repeat(walk[-1:], 80, axis=0)
    share = stuck_share(np.concatenate([walk, still]))
    assert share == 51 / 100
    assert share > STUCK_SHARE
    still = np.repeat(walk[-1:], 79, axis=0)  # one step fewer: exactly half, not "above 0.5"
    assert stuck_share(np.concatenate([walk, still])) == 0.5


def test_back_and_forth_in_a_corridor_is_stuck():
    there = _line(20, 0.1)  # 2 m
    trajectory = np.concatenate([there, there[::-1]] * 8)
    assert stuck_share(trajectory) > STUCK_SHARE


def test_the_kinds_in_their_order():
    circle, line = _circle(500), _line(500)
    assert failure_kind(success=True, called_stop=True, target_detected=True, positions=line) == "success"
    assert failure_kind(success=False, called_stop=True, target_detected=False, positions=line) == "never_detected"
    assert failure_kind(success=False, called_stop=True, target_detected=True, positions=line) == "stop_away"
    assert failure_kind(success=False, called_stop=True, target_detected=None, positions=line) == "stop_away"
    assert failure_kind(success=False, called_stop=False, target_detected=True, positions=circle) == "stuck"
    assert failure_kind(success=False, called_stop=False, target_detected=None, positions=line) == "exploring"
    assert failure_kind(success=False, called_stop=False, target_detected=True, positions=None) == "steps_out"


class _RecordingEnv:
    """An env that keeps the built-in env's episode record (positions, called_stop)."""

    def __init__(self, positions: np.ndarray, called_stop: bool):
        self._record = {"positions": positions, "called_stop": called_stop, "shortest_path_length": 5.0}

    def episode_record(self) -> dict:
        return dict(self._record)


def test_a_stop_as_the_budgets_last_action_is_steps_running_out():
    from imaginenav.eval.episode import outcome_fields

    # The random agent's STOP at the step limit: its steps ran out (here while circling), no STOP away.
    circling = _RecordingEnv(_circle(501), called_stop=True)
    out = outcome_fields(circling, object(), {"success": 0.0, "num_steps": 500}, [], max_steps=500)
    assert out["called_stop"] is True and out["failure_kind"] == "stuck"
    # The same STOP before the limit is a decision to stop, away from the goal.
    early = outcome_fields(circling, object(), {"success": 0.0, "num_steps": 120}, [], max_steps=500)
    assert early["failure_kind"] == "stop_away"


def test_revisit_share_counts_the_steps_that_come_back():
    assert revisit_share(_line(300)) == 0.0
    assert revisit_share(np.zeros((1, 3))) == 0.0
    # 50 steps out along a line of 0.25 m steps and 50 back: the k-th step back stands at cell
    # 50 - k; positions at least 30 steps older reach out to cell 20 + k, so it is within 1 m
    # (under 4 cells) of one of them once 50 - k - (20 + k) < 4, from k = 14 on: 37 of 100 steps.
    out = _line(51)
    path = np.concatenate([out, out[-2::-1]])
    assert STUCK_LAG == 30
    assert revisit_share(path) == 0.37
    # The whole episode counts, not only its end (stuck_share's window).
    assert revisit_share(np.concatenate([_circle(200), _line(400, step=2.0) + 100.0])) > 0.2
    assert stuck_share(np.concatenate([_circle(200), _line(400, step=2.0) + 100.0])) == 0.0
