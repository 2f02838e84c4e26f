"""The run config: which env, which agent, which components (by name, with options), the seed.

Plain data: :meth:`RunConfig.to_dict` is what a run folder's ``run.json`` records, and every
default of a component choice comes from :data:`~imaginenav.compose.registry.COMPONENT_KINDS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from imaginenav.agents.imaginenav import ImagineNavAgentConfig
from imaginenav.compose.registry import component_kind
from imaginenav.core.build import check_option_names
from imaginenav.core.errors import OptionError
from imaginenav.world.config import SensorConfig, SimConfig

__all__ = ["ComponentSpec", "RunConfig", "default_sim", "sim_for", "default_spec", "AGENT_SWITCHES", "imaginenav_config_for"]


@dataclass
class ComponentSpec:
    """A component chosen by name, with its options (keyword arguments of its builder)."""

    name: str
    """A registered name, or a user's ``package.module:Class``."""
    options: dict[str, Any] = field(default_factory=dict)
    """The builder's options (for ``module:Class``: the constructor's keyword arguments)."""


def default_spec(kind: str) -> Callable[[], ComponentSpec]:
    """A ``default_factory`` for the spec of ``kind``'s default component."""
    return lambda: ComponentSpec(component_kind(kind).default)


def default_sim() -> SimConfig:
    """The built-in world's sensors and rules with a six-camera rig (the paper's panorama)."""
    return SimConfig(sensor=SensorConfig(rig_headings_deg=SensorConfig.panorama_headings(6)))


MAX_RESOLUTION = 4096
"""The largest image side the renderer is asked for (llvmpipe's framebuffers stop far above it)."""


def sim_for(*, resolution: Sequence[int] | None = None, panorama: str = "rig", max_steps: int | None = None) -> SimConfig:
    """:func:`default_sim` with a resolution (width, height), one turning camera for
    ``panorama="turn"``, and a step limit; ``None`` keeps the default. A resolution outside
    1..``MAX_RESOLUTION`` pixels or a step limit below 1 is a ``ValueError`` naming the flag."""
    if resolution is not None:
        if len(resolution) != 2 or not all(1 <= int(v) <= MAX_RESOLUTION for v in resolution):
            raise OptionError(f"--resolution takes a width and a height of 1 to {MAX_RESOLUTION} pixels, got {list(resolution)}")
    if max_steps is not None and int(max_steps) < 1:
        raise OptionError(f"--max-steps must be at least 1, got {max_steps}")
    sim = default_sim()
    if panorama == "turn":
        sim.sensor.rig_headings_deg = (0.0,)
    if resolution:
        sim.sensor.width, sim.sensor.height = resolution
    if max_steps is not None:
        sim.max_steps = int(max_steps)
    return sim


AGENT_SWITCHES = (
    "approach_distance",
    "stop_tolerance",
    "max_approach_attempts",
    "min_waypoint_distance",
    "revisit_radius",
    "revisit_memory",
    "memory",
    "keyframe_spacing",
    "max_keyframes",
    "explored_radius",
    "max_candidates",
    "confirm_stop",
    "max_cycles",
)
"""The ImagineNav agent's fields that ``--agent-opt KEY=VALUE`` sets: our choices where the paper is
silent (the approach rule: ``approach_distance``, ``stop_tolerance``, ``max_approach_attempts``;
the revisit filter: ``revisit_radius`` (0: off), ``revisit_memory``; the near-waypoint filter), the
memory (``memory`` none | revisit | keyframes and the place memory's sizes; ``confirm_stop``) and the
cycle limit. The rest of its loop is set by ``--panorama``, the components and the env."""


def imaginenav_config_for(
    *, panorama: str = "rig", record_images: bool = True, switches: dict[str, Any] | None = None
) -> ImagineNavAgentConfig:
    """The ImagineNav agent's loop config: ``panorama``, ``record_images`` and the
    :data:`AGENT_SWITCHES` given (another key is an ``UnknownOptionError`` naming them)."""
    switches = dict(switches or {})
    check_option_names(switches, AGENT_SWITCHES, "the imaginenav agent (--agent-opt)")
    return ImagineNavAgentConfig(panorama=panorama, record_images=record_images, **switches)


@dataclass
class RunConfig:
    """One run of an agent: the env, the agent, its components, the seed."""

    env: str = "builtin"
    """Env adapter by name: builtin | habitat, or a user's ``package.module:Class``."""
    env_options: dict[str, Any] = field(default_factory=dict)
    """Options of the env adapter (for habitat: its HabitatEnvConfig fields)."""
    dataset_root: str = "data/builtin"
    """Built-in dataset folder (``imaginenav world make``)."""
    split: str = "val"
    """Dataset split."""
    sim: SimConfig = field(default_factory=default_sim)
    """Sensors and rules; a six-camera rig by default (the paper's panorama)."""
    agent: ImagineNavAgentConfig = field(default_factory=ImagineNavAgentConfig)
    """The ImagineNav agent's loop (its options when ``agent_name`` is ``imaginenav``)."""
    agent_name: str = "imaginenav"
    """The agent: imaginenav | fbe | random, or a user's ``package.module:Class``."""
    agent_options: dict[str, Any] = field(default_factory=dict)
    """Options of any other agent than ImagineNav (fbe: FBEAgentConfig fields; ``module:Class``:
    its keyword arguments)."""
    proposer: ComponentSpec | None = field(default_factory=default_spec("proposer"))
    """Waypoint proposer; None: the agent uses none."""
    synthesizer: ComponentSpec | None = field(default_factory=default_spec("synthesizer"))
    """View synthesizer; None: the agent uses none."""
    planner: ComponentSpec | None = field(default_factory=default_spec("planner"))
    """Planner; None: the agent uses none."""
    detector: ComponentSpec | None = field(default_factory=default_spec("detector"))
    """Target detector; None: the agent uses none."""
    controller: ComponentSpec | None = field(default_factory=default_spec("controller"))
    """Point-goal controller; None: the agent uses none."""
    seed: int = 0
    """Seeds python, numpy and torch, and every seeded component."""
    runs_dir: str = "runs"
    """Where run folders go by default."""

    def component(self, kind: str) -> ComponentSpec | None:
        """The spec of component kind ``kind`` (``"proposer"``, ...), None where the run has none."""
        spec: ComponentSpec | None = getattr(self, component_kind(kind).name)
        return spec

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def run_name(self, episode_id: str) -> str:
        """The one place run names are built."""
        if self.agent_name != "imaginenav":
            return f"{self.split}_ep{episode_id}_{self.agent_name.split(':')[-1]}_s{self.seed}"
        names = "-".join(
            spec.name if spec is not None else "-" for spec in (self.proposer, self.synthesizer, self.planner, self.controller)
        )
        return f"{self.split}_ep{episode_id}_{names}_s{self.seed}"
