"""Components, envs and agents by name: one registry per kind, and the table of the agent's kinds.

Every entry names a builder at the end of the component's own module (``build_x(options, ctx)``,
see :mod:`imaginenav.core.build`) and what it takes as options (an ``OptionSchema``: the config
dataclass or class its options are the fields or keywords of, checked before anything is built,
see :func:`imaginenav.compose.build.check_options`), imported only when chosen: a backend whose optional dependency
is missing is still listed, and says what to install when chosen. A name of the form
``package.module:Class`` is a user's component, built as ``Class(**options)``.
"""

from __future__ import annotations

from dataclasses import dataclass

from imaginenav.core.build import OptionSchema
from imaginenav.core.perception import DEFAULT_PERCEPTION, PERCEPTION_DETECTOR
from imaginenav.core.protocols import Planner, PointGoalController, TargetDetector, ViewSynthesizer, WaypointProposer
from imaginenav.core.registry import Registry

__all__ = [
    "PROPOSERS",
    "SYNTHESIZERS",
    "PLANNERS",
    "DETECTORS",
    "CONTROLLERS",
    "ENVS",
    "AGENTS",
    "AGENT_COMPONENTS",
    "ComponentKind",
    "COMPONENT_KINDS",
    "component_kind",
]

PROPOSERS = Registry("proposer")
PROPOSERS.register(
    "where2imagine",
    "imaginenav.proposers.where2imagine:build_where2imagine_proposer",
    description="learned ResNet-18 waypoints (paper 3.2)",
    options=OptionSchema(("imaginenav.proposers.where2imagine:Where2ImagineProposer",), given=("camera_height",)),
)
PROPOSERS.register(
    "uniform",
    "imaginenav.proposers.uniform:build_uniform_proposer",
    description="2 m along each view (w/o Where2Imagine)",
    options=OptionSchema(("imaginenav.proposers.uniform:UniformProposer",), given=("camera_height",)),
)
PROPOSERS.register(
    "none",
    "imaginenav.proposers.uniform:build_no_imagination_proposer",
    description="current views, 2 m along the chosen one (w/o Imagination)",
    options=OptionSchema(("imaginenav.proposers.uniform:NoImaginationProposer",), given=("camera_height",)),
)

SYNTHESIZERS = Registry("synthesizer")
SYNTHESIZERS.register(
    "warp",
    "imaginenav.synthesizers.warp:build_warp_synthesizer",
    description="RGB-D forward warping with a z-buffer (CPU)",
    options=OptionSchema(("imaginenav.synthesizers.warp:WarpConfig",)),
)
SYNTHESIZERS.register(
    "oracle",
    "imaginenav.synthesizers.oracle:build_oracle_synthesizer",
    description="renders the true view at the pose (ImagineNav-Oracle)",
    options=OptionSchema(("imaginenav.synthesizers.oracle:OracleSynthesizer",), given=("camera_height", "renderer")),
)
SYNTHESIZERS.register(
    "remote",
    "imaginenav.synthesizers.remote:build_remote_synthesizer",
    description="an NVS server over HTTP (diffusion models)",
    options=OptionSchema(("imaginenav.synthesizers.remote:RemoteViewSynthesizer",)),
)

PLANNERS = Registry("planner")
PLANNERS.register(
    "semantic",
    "imaginenav.planners.semantic:build_semantic_planner",
    description="offline stand-in: target pixels, then free space",
    options=OptionSchema(("imaginenav.planners.semantic:SemanticPlannerConfig",)),
)
PLANNERS.register(
    "vlm",
    "imaginenav.planners.vlm:build_vlm_planner",
    install_hint="openai (installed with imaginenav)",
    description="a VLM over an OpenAI-compatible API (paper 3.3)",
    options=OptionSchema(("imaginenav.planners.vlm:VLMPlannerConfig", "imaginenav.vlm.client:VLMConfig"), given=("vlm",)),
)
PLANNERS.register(
    "random",
    "imaginenav.planners.random_planner:build_random_planner",
    description="uniformly random option (the floor)",
    options=OptionSchema(("imaginenav.planners.random_planner:RandomPlanner",)),
)

DETECTORS = Registry("detector")
DETECTORS.register(
    "semantic",
    "imaginenav.detectors.semantic:build_semantic_detector",
    description="ground-truth masks of the built-in world (oracle)",
    options=OptionSchema(("imaginenav.detectors.semantic:SemanticDetector",), given=("category_table",)),
)
DETECTORS.register(
    "learned",
    "imaginenav.detectors.learned:build_learned_detector",
    install_hint="a segmentation checkpoint (scripts/train_perception.sh; --detector-opt checkpoint=PATH)",
    description="the learned segmentation model's masks, with depth",
    options=OptionSchema(("imaginenav.detectors.learned:LearnedDetector",), given=("segmenter",)),
)
DETECTORS.register(
    "vlm",
    "imaginenav.detectors.vlm:build_vlm_detector",
    description="asks the VLM whether and where the target is",
    options=OptionSchema(("imaginenav.detectors.vlm:VLMDetectorConfig", "imaginenav.vlm.client:VLMConfig"), given=("vlm",)),
)

CONTROLLERS = Registry("controller")
CONTROLLERS.register(
    "geometric",
    "imaginenav.controllers.geometric:build_geometric_controller",
    description="local obstacle map from depth, planned discrete actions",
    options=OptionSchema(("imaginenav.controllers.geometric:GeometricControllerConfig",)),
)
CONTROLLERS.register(
    "ver",
    "imaginenav.controllers.ver:build_ver_controller",
    install_hint="a habitat-baselines PointNav checkpoint (--controller-opt checkpoint=PATH)",
    description="VER PointNav policy (habitat-baselines layout)",
    options=OptionSchema(("imaginenav.controllers.ver:VERControllerConfig",), extra=("checkpoint", "device")),
)

ENVS = Registry("env")
ENVS.register(
    "builtin",
    "imaginenav.envs.builtin:build_builtin_env",
    description="the built-in procedural houses",
    options=OptionSchema(("imaginenav.envs.builtin:BuiltinEnvConfig",), given=("dataset_root", "split", "sim")),
)
ENVS.register(
    "habitat",
    "imaginenav.envs.habitat.env:build_habitat_env",
    install_hint="habitat-sim and habitat-lab 0.3.x (see docs/backends.md)",
    description="Habitat 3.0 (HM3D v2, HSSD)",
    options=OptionSchema(("imaginenav.envs.habitat.config:HabitatEnvConfig",)),
)

AGENTS = Registry("agent")
AGENTS.register(
    "imaginenav",
    "imaginenav.agents.imaginenav:build_imaginenav_agent",
    description="ImagineNav: imagine, choose, drive (the paper's agent)",
    options=OptionSchema(("imaginenav.agents.imaginenav:ImagineNavAgentConfig",)),
)
AGENTS.register(
    "fbe",
    "imaginenav.agents.fbe:build_fbe_agent",
    description="frontier-based exploration (table 1's baseline)",
    options=OptionSchema(("imaginenav.agents.fbe:FBEAgentConfig",)),
)
AGENTS.register(
    "random",
    "imaginenav.agents.baselines:build_random_agent",
    description="random moves, STOP at the step limit (the floor)",
    options=OptionSchema(("imaginenav.agents.baselines:RandomAgent",), given=("seed", "max_steps")),
)

AGENT_COMPONENTS: dict[str, tuple[str, ...]] = {"fbe": ("detector",), "random": ()}
"""The component kinds a registered agent other than ImagineNav uses (ImagineNav and a user's
``module:Class`` agent get every kind): a run builds no others."""


@dataclass(frozen=True)
class ComponentKind:
    """One kind of component of the agent: its name, its registry and the default choice."""

    name: str
    """The kind (``"proposer"``): the run config's field and the ``--<kind>`` flag."""
    registry: Registry
    """The registry its names are looked up in."""
    default: str
    """The name chosen when none is given."""
    protocol: type
    """The Protocol of :mod:`imaginenav.core.protocols` every component of this kind implements."""


COMPONENT_KINDS: tuple[ComponentKind, ...] = (
    ComponentKind("proposer", PROPOSERS, "where2imagine", WaypointProposer),
    ComponentKind("synthesizer", SYNTHESIZERS, "warp", ViewSynthesizer),
    ComponentKind("planner", PLANNERS, "semantic", Planner),
    ComponentKind("detector", DETECTORS, PERCEPTION_DETECTOR[DEFAULT_PERCEPTION], TargetDetector),
    ComponentKind("controller", CONTROLLERS, "geometric", PointGoalController),
)
"""The agent's component kinds, in the order they are built (building may draw on the seeded
random streams, so the order is part of a run's reproducibility), with their defaults."""


def component_kind(name: str) -> ComponentKind:
    """The row of :data:`COMPONENT_KINDS` for kind ``name``."""
    for kind in COMPONENT_KINDS:
        if kind.name == name:
            return kind
    raise KeyError(f"unknown component kind {name!r}; kinds: {', '.join(k.name for k in COMPONENT_KINDS)}")
