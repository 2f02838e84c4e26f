"""Building a run from its config: the env, the components, the agent.

Components are built in the order of :data:`~imaginenav.compose.registry.COMPONENT_KINDS` (a
builder may draw on the seeded random streams). A registered name calls its builder with
``(options, ctx)``; a user's ``package.module:Class`` is built as ``Class(**options)`` and bound to
the env where it is ``EnvBound``. Every component must implement its kind's Protocol (a class that
subclasses the Protocol inherits its defaults: ``needs_semantics`` False, ``imagine_batch`` one
``imagine`` per pose); one that does not is refused with the members it lacks. What composition
then asks of a component (does it imagine, does it need semantics) it reads from those members.
"""

from __future__ import annotations

import dataclasses
import random
from typing import Any

import numpy as np

from imaginenav.compose.config import ComponentSpec, RunConfig
from imaginenav.compose.registry import AGENTS, COMPONENT_KINDS, ENVS
from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.errors import InputError
from imaginenav.core.protocols import Agent, EnvBound, missing_members
from imaginenav.core.registry import Registry

__all__ = [
    "IMAGINENAV",
    "NotAComponentError",
    "seed_everything",
    "check_names",
    "check_options",
    "build_env",
    "build_component",
    "build_parts",
    "build_agent",
    "build_agent_in",
]


class NotAComponentError(InputError, TypeError, ValueError):
    """A ``module:Class`` (or a builder's result) that does not implement its kind's Protocol; a
    ``ValueError`` too, so that older callers catch it like any bad option."""


IMAGINENAV = "imaginenav"
"""The ImagineNav agent's registered name."""


def seed_everything(seed: int) -> None:
    """Seed python's, numpy's and torch's global random streams."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    try:
        import torch

        torch.manual_seed(seed)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def check_names(config: RunConfig) -> None:
    """Fail now, naming the choices, on a component name that is neither registered nor a
    ``module:Class`` (before any env is built)."""
    for kind in COMPONENT_KINDS:
        spec = config.component(kind.name)
        if spec is not None:
            kind.registry.check_name(spec.name)


def check_options(config: RunConfig) -> None:
    """Fail now, listing the unknown keys and the known ones, on options that a component, the
    agent or the env does not take (read from each registry entry's ``OptionSchema``, or a user's
    ``module:Class`` keywords), before any env, model or job is built."""
    check_names(config)
    for kind in COMPONENT_KINDS:
        spec = config.component(kind.name)
        if spec is not None:
            kind.registry.check_options(spec.name, spec.options, flag=f"--{kind.name}-opt")
    if config.agent_name != IMAGINENAV:  # ImagineNav's options are the run config's typed loop config
        AGENTS.check_options(config.agent_name, config.agent_options, flag="--agent-opt")
    ENVS.check_options(config.env, config.env_options, flag="--env-opt")


def build_env(config: RunConfig) -> Any:
    """The env adapter named by ``config.env``."""
    if config.env not in ENVS:
        factory = ENVS.resolve(config.env)  # a user's module:Class
        return factory(**keyword_options(factory, config.env_options))
    builder = ENVS.resolve(config.env)
    return builder(dict(config.env_options), dataset_root=config.dataset_root, split=config.split, sim=config.sim)


def build_component(registry: Registry, spec: ComponentSpec, ctx: BuildContext, protocol: type) -> Any:
    """One component (or agent) from its spec: a registered builder, or a user's ``module:Class``
    (bound to the env when it is ``EnvBound``); refused unless it implements ``protocol``."""
    if spec.name in registry:
        component = registry.resolve(spec.name)(dict(spec.options), ctx)
    else:
        factory = registry.resolve(spec.name)
        component = factory(**keyword_options(factory, spec.options))
        if ctx.env is not None and isinstance(component, EnvBound):
            component.bind(ctx.env)
    if not isinstance(component, protocol):
        raise NotAComponentError(
            f"{registry.kind} {spec.name!r} ({type(component).__name__}) does not implement {protocol.__name__}: "
            f"it lacks {', '.join(missing_members(component, protocol))} (subclass imaginenav.core.protocols."
            f"{protocol.__name__} to inherit its defaults)"
        )
    return component


def _context(config: RunConfig, env: Any, **extra: Any) -> BuildContext:
    return BuildContext(
        camera_spec=env.camera_spec,
        category_table=dict(env.category_table),
        seed=config.seed,
        env=env,
        turn_angle_deg=config.sim.turn_angle_deg,
        **extra,
    )


def _check_semantics(specs: dict[str, ComponentSpec], parts: dict[str, Any]) -> None:
    """A planner that reads the imagined views' semantic channel needs a synthesizer that makes one."""
    synthesizer, planner = parts.get("synthesizer"), parts.get("planner")
    if synthesizer is not None and planner is not None and not synthesizer.has_semantics and planner.needs_semantics:
        raise ValueError(
            f"planner {specs['planner'].name!r} reads the imagined views' semantic channel, which synthesizer "
            f"{specs['synthesizer'].name!r} does not produce; choose the 'vlm' planner or a synthesizer with semantics"
        )


def build_parts(config: RunConfig, ctx: BuildContext) -> dict[str, Any]:
    """Every component the run config names, by kind. The synthesizer is None when the run does
    not imagine (``agent.imagine`` off, or a proposer that does not use imagination)."""
    parts: dict[str, Any] = {}
    specs: dict[str, ComponentSpec] = {}
    for kind in COMPONENT_KINDS:
        spec = config.component(kind.name)
        if spec is None:
            continue
        specs[kind.name] = spec
        proposer = parts.get("proposer")
        if kind.name == "synthesizer" and not (config.agent.imagine and (proposer is None or proposer.uses_imagination)):
            parts[kind.name] = None
            continue
        parts[kind.name] = build_component(kind.registry, spec, ctx, kind.protocol)
        _check_semantics(specs, parts)
    return parts


def _imaginenav_options(config: RunConfig, ctx: BuildContext, parts: dict[str, Any]) -> dict[str, Any]:
    """The ImagineNav agent's loop for this env: imagination as built, the env's turn step, and
    the turning panorama when the env has one camera."""
    agent = dataclasses.replace(config.agent, imagine=parts.get("synthesizer") is not None, turn_angle_deg=ctx.turn_angle_deg)
    if len(ctx.camera_spec.rig_headings) == 1:
        agent = dataclasses.replace(agent, panorama="turn")
    return dataclasses.asdict(agent)


def build_agent(config: RunConfig, env: Any, *, target_name: str | None = None) -> Any:
    """The agent named by ``config.agent_name``, with the components the config names, for ``env``."""
    return build_agent_in(config, _context(config, env), target_name=target_name)


def build_agent_in(config: RunConfig, ctx: BuildContext, *, target_name: str | None = None) -> Any:
    """:func:`build_agent` in a given context: a robot's cameras and category table, no env
    (``ctx.env`` None: a component that must bind to a simulator is refused by its builder)."""
    parts = build_parts(config, ctx)
    ctx = dataclasses.replace(ctx, parts=parts, target_name=target_name)
    # The ImagineNav agent's options are the run config's typed loop config; other agents take plain options.
    options = _imaginenav_options(config, ctx, parts) if config.agent_name == IMAGINENAV else dict(config.agent_options)
    return build_component(AGENTS, ComponentSpec(config.agent_name, options), ctx, Agent)
