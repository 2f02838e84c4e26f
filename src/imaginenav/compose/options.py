"""The command line's face of a run config: flat options whose flags :mod:`imaginenav.core.flags`
generates (``--planner vlm --planner-opt model=x --resolution 64 64 ...``), also read from
``--config FILE``.

:class:`RunOptions` is what ``imaginenav run`` and ``imaginenav eval`` share;
:class:`EpisodeChoice` and :class:`DemoOptions` are ``run``'s and ``demo``'s own.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Any, Literal

from imaginenav.compose.config import ComponentSpec, RunConfig, imaginenav_config_for, sim_for
from imaginenav.compose.registry import AGENT_COMPONENTS, AGENTS, COMPONENT_KINDS, ENVS, component_kind
from imaginenav.core.errors import InputError, OptionError
from imaginenav.core.flags import add_dataclass_arguments, dataclass_from_args
from imaginenav.core.perception import PERCEPTION_DETECTOR, PERCEPTION_PLANNER_SEMANTICS

__all__ = [
    "RunOptions",
    "EpisodeChoice",
    "DemoOptions",
    "parse_options",
    "add_run_arguments",
    "run_options_from_args",
    "components_epilog",
    "given_run_options",
    "check_flags_used",
]


@dataclass
class RunOptions:
    """The dataset and env, the agent's components by name with their options, the sensors, the seed."""

    dataset: str = "data/builtin"
    """Built-in dataset folder (imaginenav world make)."""
    split: str = "val"
    """Dataset split."""
    env: str = "builtin"
    """Env adapter: builtin, habitat, or package.module:Class."""
    agent: str = "imaginenav"
    """The agent: imaginenav, fbe, random, or package.module:Class (fbe uses only the detector, random none)."""
    proposer: str = component_kind("proposer").default
    """Waypoint proposer by name (listed below), or package.module:Class."""
    synthesizer: str = component_kind("synthesizer").default
    """View synthesizer by name (listed below), or package.module:Class."""
    planner: str = component_kind("planner").default
    """Planner by name (listed below), or package.module:Class."""
    detector: str = component_kind("detector").default
    """Target detector by name (listed below), or package.module:Class."""
    controller: str = component_kind("controller").default
    """Point-goal controller by name (listed below), or package.module:Class."""
    panorama: Literal["rig", "turn"] = "rig"
    """Six-camera rig, or one camera turning."""
    perception: Literal["learned", "oracle"] | None = None
    """Where the target is seen: learned (the segmentation model on the observed and the imagined
    views; the default when not given) or oracle (the ground-truth labels: an oracle row, never the
    default). It replaces the default detector (learned | semantic) and sets the semantic planner's
    semantics (learned | labels) unless --planner-opt semantics=... is given."""
    memory: Literal["none", "revisit", "keyframes"] | None = None
    """The ImagineNav agent's memory: none (the paper's), revisit (recent cycle starts; the default
    when not given) or keyframes (the place memory with backtracking, and the check before stopping);
    the same as --agent-opt memory=... (``agents.memory.MEMORY_AGENT_OPTIONS``)."""
    resolution: tuple[int, int] | None = None
    """Image width and height in pixels (None: the sensor's 256 256)."""
    vlm_base_url: str | None = None
    """OpenAI-compatible server, e.g. http://127.0.0.1:8000/v1."""
    vlm_model: str | None = None
    """Model name, e.g. gpt-4o-mini."""
    vlm_api_key_env: str | None = None
    """Environment variable holding the API key."""
    max_steps: int | None = None
    """Episode step limit (None: 500, habitat's)."""
    seed: int = 0
    """Seed of the run."""
    env_options: dict[str, Any] = field(default_factory=dict)
    """Env adapter options (--env-opt KEY=VALUE, repeatable)."""
    component_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Each component's options by kind (--proposer-opt KEY=VALUE, ..., repeatable)."""
    agent_options: dict[str, Any] = field(default_factory=dict)
    """The agent's options (--agent-opt KEY=VALUE, repeatable); for ImagineNav its switches
    (``compose.config.AGENT_SWITCHES``: revisit_radius=0 turns the revisit filter off, ...)."""

    def uses_component(self, kind: str) -> bool:
        """Whether the chosen agent uses component kind ``kind``."""
        return kind in AGENT_COMPONENTS.get(self.agent, tuple(k.name for k in COMPONENT_KINDS))

    def component_name(self, kind: str) -> str:
        """The name chosen for component kind ``kind`` (``--perception`` replaces the default detector)."""
        name: str = getattr(self, component_kind(kind).name)
        if kind == "detector" and self.perception is not None and name == component_kind("detector").default:
            name = PERCEPTION_DETECTOR[self.perception]
        return name

    def options_of(self, kind: str) -> dict[str, Any]:
        """The options given for component kind ``kind`` (with ``--perception``, the semantic
        planner's ``semantics`` where not given)."""
        options = dict(self.component_options.get(kind, {}))
        if kind == "planner" and self.perception is not None and self.component_name("planner") == "semantic":
            options.setdefault("semantics", PERCEPTION_PLANNER_SEMANTICS[self.perception])
        return options

    def vlm_client_options(self) -> dict[str, Any]:
        """The ``--vlm-*`` flags given, as VLM client options."""
        vlm: dict[str, Any] = {}
        for key, value in (("base_url", self.vlm_base_url), ("model", self.vlm_model), ("api_key_env", self.vlm_api_key_env)):
            if value:
                vlm[key] = value
        return vlm

    def imaginenav_switches(self) -> dict[str, Any]:
        """The ImagineNav agent's switches: ``--memory``'s (``agents.memory.MEMORY_AGENT_OPTIONS``),
        then ``--agent-opt`` (a key given there wins)."""
        from imaginenav.agents.memory import MEMORY_AGENT_OPTIONS

        memory = dict(MEMORY_AGENT_OPTIONS[self.memory]) if self.memory is not None else {}
        return {**memory, **self.agent_options}

    def run_config(self) -> RunConfig:
        """The ImagineNav run these options describe (the ``--vlm-*`` flags go to every ``vlm`` component)."""
        vlm = self.vlm_client_options()
        imaginenav = self.agent == "imaginenav"  # its --agent-opt are switches of its typed loop config
        specs: dict[str, Any] = {}
        for kind in COMPONENT_KINDS:
            if not self.uses_component(kind.name):
                specs[kind.name] = None
                continue
            name, options = self.component_name(kind.name), self.options_of(kind.name)
            if name == "vlm":
                options = {**vlm, **options}
            specs[kind.name] = ComponentSpec(name, options)
        return RunConfig(
            env=self.env,
            env_options=dict(self.env_options),
            dataset_root=self.dataset,
            split=self.split,
            sim=sim_for(resolution=self.resolution, panorama=self.panorama, max_steps=self.max_steps),
            agent=imaginenav_config_for(panorama=self.panorama, switches=self.imaginenav_switches() if imaginenav else None),
            agent_name=self.agent,
            agent_options={} if imaginenav else dict(self.agent_options),
            seed=self.seed,
            **specs,
        )


@dataclass
class EpisodeChoice:
    """Which episode ``imaginenav run`` runs, and where its folder goes."""

    episode: str | None = None
    """Episode id (None: one at random from the split)."""
    goal: str | None = None
    """Any object category the house has (open vocabulary)."""
    out: str | None = None
    """Run folder (None: runs/<name>)."""


@dataclass
class DemoOptions:
    """``imaginenav demo``: where the small dataset and the run folder go."""

    out: str = "runs/demo"
    """Run folder."""
    dataset: str = "data/demo"
    """Demo dataset folder (made there if missing)."""
    shortest_path: bool = False
    """Drive the shortest-path oracle instead."""


def parse_options(pairs: list[str] | None) -> dict[str, Any]:
    """``key=value`` pairs; values parsed as JSON where they are JSON (numbers, true, lists), else text."""
    out: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise OptionError(f"expected key=value, got {pair!r}")
        try:
            out[key.replace("-", "_")] = json.loads(value)
        except json.JSONDecodeError:
            out[key.replace("-", "_")] = value
    return out


def components_epilog() -> str:
    """The registered names of every component kind and env, with what each is (for ``--help``)."""
    lines = ["components (--<kind> NAME, or a user's package.module:Class; --<kind>-opt KEY=VALUE its options):"]
    for kind in COMPONENT_KINDS:
        lines.append(f"  {kind.name} (default {kind.default}):")
        lines.extend(f"    {name:<14} {text}" for name, text in kind.registry.describe().items())
    lines.append("  agent (default imaginenav):")
    lines.extend(f"    {name:<14} {text}" for name, text in AGENTS.describe().items())
    lines.append("  env (default builtin):")
    lines.extend(f"    {name:<14} {text}" for name, text in ENVS.describe().items())
    return "\n".join(lines)


def add_run_arguments(
    parser: argparse.ArgumentParser, *, exclude: Collection[str] = (), defaults: RunOptions | None = None
) -> None:
    """The flags of :class:`RunOptions` (less ``exclude``; ``defaults``: other defaults), ``--env-opt``
    and ``--<kind>-opt`` (repeatable ``KEY=VALUE``)."""
    add_dataclass_arguments(parser, RunOptions, exclude=tuple(exclude), defaults=defaults)
    if "env_options" not in exclude:
        parser.add_argument("--env-opt", action="append", metavar="KEY=VALUE", help="env adapter option (repeatable)")
    parser.add_argument(
        "--agent-opt",
        action="append",
        metavar="KEY=VALUE",
        help="option of the agent (repeatable); imaginenav: one of its switches (revisit_radius, approach_distance, ...)",
    )
    for kind in COMPONENT_KINDS:
        parser.add_argument(f"--{kind.name}-opt", action="append", metavar="KEY=VALUE", help=f"{kind.name} option (repeatable)")


def run_options_from_args(namespace: argparse.Namespace) -> RunOptions:
    """:class:`RunOptions` from flags added by :func:`add_run_arguments`."""
    options = dataclass_from_args(RunOptions, namespace)
    options.env_options = parse_options(getattr(namespace, "env_opt", None))
    options.agent_options = parse_options(getattr(namespace, "agent_opt", None))
    if options.memory is not None and options.agent != "imaginenav":
        raise UnusedFlagError(f"--memory: the {options.agent} agent has no memory to choose; leave --memory out")
    AGENTS.check_name(options.agent)  # fail now, naming the choices
    options.component_options = {
        kind.name: parse_options(getattr(namespace, f"{kind.name}_opt", None)) for kind in COMPONENT_KINDS
    }
    return options


class UnusedFlagError(InputError, ValueError):
    """A flag that the command would not use (a component the agent has none of, an option of a
    method that takes none): refused rather than ignored."""


def given_run_options(options: RunOptions, given: Collection[str] | None = None) -> set[str]:
    """The fields of ``options`` that were set: those named in ``given`` (the flags given, from
    :func:`imaginenav.core.flags.given_flags`), those that differ from the defaults, and
    ``agent_options`` / ``component_options:<kind>`` where options were given."""
    defaults = RunOptions()
    out = {str(name) for name in (given or ())}
    out |= {
        f
        for f in RunOptions.__dataclass_fields__
        if f not in ("component_options",) and getattr(options, f) != getattr(defaults, f)
    }
    out.discard("component_options")
    if not options.agent_options:
        out.discard("agent_options")
    out |= {f"component_options:{kind}" for kind, opts in options.component_options.items() if opts}
    return out


def check_flags_used(options: RunOptions, given: Collection[str] | None = None) -> None:
    """Refuse, naming the flag, what the chosen agent would not use: a component kind it has none
    of (``--agent fbe --planner vlm``) or an ``--agent-opt`` the ImagineNav agent has no switch for
    (``compose.config.AGENT_SWITCHES``; the rest of its loop is set by ``--panorama`` and the components)."""
    fields = given_run_options(options, given)
    kinds = [kind.name for kind in COMPONENT_KINDS if options.uses_component(kind.name)]
    for kind in COMPONENT_KINDS:
        if options.uses_component(kind.name):
            continue
        for field_name, flag in ((kind.name, f"--{kind.name}"), (f"component_options:{kind.name}", f"--{kind.name}-opt")):
            if field_name in fields:
                raise UnusedFlagError(
                    f"{flag}: agent {options.agent!r} has no {kind.name} (it uses: {', '.join(kinds) or 'no components'}); "
                    f"leave {flag} out"
                )
    if options.agent == "imaginenav" and options.agent_options:
        imaginenav_config_for(switches=options.agent_options)  # only its switches: another key is refused, naming them
