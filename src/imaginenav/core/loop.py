"""The one episode loop: an agent acting in a habitat-style env until the episode is over.

``run``, ``demo``, ``eval``, the demonstrator's recordings and ``Benchmark`` all drive episodes
through :func:`drive_episode`, so "what happens between two steps" is written once. It knows only
the env and agent contracts (``reset``/``step``/``episode_over``/``get_metrics`` and
``reset``/``act``), never a simulator.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol

__all__ = ["StepEnv", "ActingAgent", "StepHook", "action_id", "drive_episode"]


class StepEnv(Protocol):
    """The part of a habitat-style env the loop uses."""

    def step(self, action: int) -> dict[str, Any]: ...

    @property
    def episode_over(self) -> bool: ...

    def get_metrics(self) -> dict[str, Any]: ...


class ActingAgent(Protocol):
    """habitat-lab's ``Agent``: ``act`` returns an action id or ``{"action": id}``."""

    def reset(self) -> None: ...

    def act(self, observations: Mapping[str, Any]) -> int | Mapping[str, Any]: ...


StepHook = Callable[[int, Mapping[str, Any]], None]
"""``hook(action, observations_after)``, called after every step."""


def action_id(action: int | Mapping[str, Any]) -> int:
    """habitat's two spellings of an action, ``id`` and ``{"action": id}``, as the id."""
    if isinstance(action, Mapping):
        if "action" not in action:
            raise ValueError(f"an agent's action mapping needs an 'action' key, got {sorted(action)}")
        return int(action["action"])
    return int(action)


def drive_episode(
    env: StepEnv,
    agent: ActingAgent,
    observations: Mapping[str, Any],
    *,
    reset_agent: bool = True,
    on_step: StepHook | None = None,
) -> dict[str, Any]:
    """Run ``agent`` from ``observations`` (what the env's ``reset`` returned) to the episode's
    end; returns ``env.get_metrics()``. ``on_step`` sees each action and the observations after it."""
    if reset_agent:
        agent.reset()
    obs = observations
    while not env.episode_over:
        action = action_id(agent.act(obs))
        obs = env.step(action)
        if on_step is not None:
            on_step(action, obs)
    return env.get_metrics()
