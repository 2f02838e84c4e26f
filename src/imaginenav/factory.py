"""Builds everything from config: registries by name, the run config, the agent, the env.

Every kind of component has one ``Registry``; each entry names a builder ``f(options, ctx)``
(lazily imported), so a backend whose optional dependency is missing is still listed and says
what to install when chosen. A name of the form ``package.module:Class`` is a user's component,
built as ``Class(**options)`` (and ``bind(env)`` called where it has one).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from imaginenav.agents.imaginenav import ImagineNavAgent, ImagineNavAgentConfig
from imaginenav.core.observations import CameraSpec
from imaginenav.core.registry import Registry
from imaginenav.world.config import SensorConfig, SimConfig

logger = logging.getLogger(__name__)

__all__ = [
    "PROPOSERS",
    "SYNTHESIZERS",
    "PLANNERS",
    "DETECTORS",
    "CONTROLLERS",
    "ComponentSpec",
    "RunConfig",
    "BuildContext",
    "build_env",
    "build_agent",
    "config_from_args",
    "add_component_arguments",
    "run_episode",
    "run_episode_to_folder",
    "run_demo",
]

PROPOSERS = Registry("proposer")
PROPOSERS.register("where2imagine", "imaginenav.factory:_build_where2imagine", description="learned ResNet-18 waypoints (paper 3.2)")
PROPOSERS.register("uniform", "imaginenav.factory:_build_uniform", description="2 m along each view (w/o Where2Imagine)")
PROPOSERS.register("none", "imaginenav.factory:_build_no_imagination", description="current views, 2 m along the chosen one (w/o Imagination)")

SYNTHESIZERS = Registry("synthesizer")
SYNTHESIZERS.register("warp", "imaginenav.factory:_build_warp", description="RGB-D forward warping with a z-buffer (CPU)")
SYNTHESIZERS.register("oracle", "imaginenav.factory:_build_oracle", description="renders the true view at the pose (ImagineNav-Oracle)")
SYNTHESIZERS.register("remote", "imaginenav.factory:_build_remote", description="an NVS server over HTTP (diffusion models)")

PLANNERS = Registry("planner")
PLANNERS.register("semantic", "imaginenav.factory:_build_semantic_planner", description="offline stand-in: target pixels, then free space")
PLANNERS.register("vlm", "imaginenav.factory:_build_vlm_planner", install_hint="openai (installed with imaginenav)", description="a VLM over an OpenAI-compatible API (paper 3.3)")
PLANNERS.register("random", "imaginenav.factory:_build_random_planner", description="uniformly random option (the floor)")

DETECTORS = Registry("detector")
DETECTORS.register("semantic", "imaginenav.factory:_build_semantic_detector", description="ground-truth masks of the built-in world (oracle)")
DETECTORS.register("vlm", "imaginenav.factory:_build_vlm_detector", description="asks the VLM whether and where the target is")

CONTROLLERS = Registry("controller")
CONTROLLERS.register("geometric", "imaginenav.factory:_build_geometric", description="local obstacle map from depth, planned discrete actions")
CONTROLLERS.register("ver", "imaginenav.factory:_build_ver", install_hint="a habitat-baselines PointNav checkpoint (--controller-opt checkpoint=PATH)", description="VER PointNav policy (habitat-baselines layout)")

ENVS = Registry("env")
ENVS.register("builtin", "imaginenav.factory:_build_builtin_env", description="the built-in procedural houses")
ENVS.register(
    "habitat",
    "imaginenav.factory:_build_habitat_env",
    install_hint="habitat-sim and habitat-lab 0.3.x (see docs/backends.md)",
    description="Habitat 3.0 (HM3D v2, HSSD)",
)


@dataclass
class ComponentSpec:
    """A component chosen by name, with its options (keyword arguments of its builder)."""

    name: str
    options: dict[str, Any] = field(default_factory=dict)


def _default_sim() -> SimConfig:
    return SimConfig(sensor=SensorConfig(rig_headings_deg=SensorConfig.panorama_headings(6)))


@dataclass
class RunConfig:
    """One run of the ImagineNav agent: the env, the components and the agent loop."""

    env: str = "builtin"
    """Env adapter by name: builtin | habitat."""
    env_options: dict[str, Any] = field(default_factory=dict)
    """Options of the env adapter (for habitat: its HabitatEnvConfig fields)."""
    dataset_root: str = "data/builtin"
    """Built-in dataset folder (``imaginenav world make``)."""
    split: str = "val"
    """Dataset split."""
    sim: SimConfig = field(default_factory=_default_sim)
    """Sensors and rules; a six-camera rig by default (the paper's panorama)."""
    agent: ImagineNavAgentConfig = field(default_factory=ImagineNavAgentConfig)
    """The agent loop."""
    proposer: ComponentSpec = field(default_factory=lambda: ComponentSpec("where2imagine"))
    synthesizer: ComponentSpec = field(default_factory=lambda: ComponentSpec("warp"))
    planner: ComponentSpec = field(default_factory=lambda: ComponentSpec("semantic"))
    detector: ComponentSpec = field(default_factory=lambda: ComponentSpec("semantic"))
    controller: ComponentSpec = field(default_factory=lambda: ComponentSpec("geometric"))
    seed: int = 0
    """Seeds python, numpy and torch, and every seeded component."""
    runs_dir: str = "runs"
    """Where run folders go by default."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def run_name(self, episode_id: str) -> str:
        """The one place run names are built."""
        return (
            f"{self.split}_ep{episode_id}_{self.proposer.name}-{self.synthesizer.name}-{self.planner.name}"
            f"-{self.controller.name}_s{self.seed}"
        )


@dataclass
class BuildContext:
    """What builders may use: the env's camera spec and category table, the env itself, the seed."""

    camera_spec: CameraSpec
    category_table: dict[str, int]
    seed: int
    env: Any = None


# ------------------------------------------------------------------------------------ builders
def _build_where2imagine(options: dict, ctx: BuildContext):
    from imaginenav.proposers.where2imagine import Where2ImagineProposer

    return Where2ImagineProposer(camera_height=ctx.camera_spec.camera_height, **options)


def _build_uniform(options: dict, ctx: BuildContext):
    from imaginenav.proposers.uniform import UniformProposer

    return UniformProposer(camera_height=ctx.camera_spec.camera_height, **options)


def _build_no_imagination(options: dict, ctx: BuildContext):
    from imaginenav.proposers.uniform import NoImaginationProposer

    return NoImaginationProposer(camera_height=ctx.camera_spec.camera_height, **options)


def _config_of(cls, options: dict):
    """Build config dataclass ``cls`` from options, naming unknown keys."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for {cls.__name__}; known: {sorted(names)}")
    return cls(**options)


def _build_warp(options: dict, ctx: BuildContext):
    from imaginenav.synthesizers.warp import WarpConfig, WarpSynthesizer

    return WarpSynthesizer(_config_of(WarpConfig, options))


def _build_oracle(options: dict, ctx: BuildContext):
    from imaginenav.synthesizers.oracle import OracleSynthesizer

    synth = OracleSynthesizer(camera_height=ctx.camera_spec.camera_height, **options)
    if ctx.env is not None:
        synth.bind(ctx.env)
    return synth


def _build_remote(options: dict, ctx: BuildContext):
    from imaginenav.synthesizers.remote import RemoteViewSynthesizer

    return RemoteViewSynthesizer(**options)


def _build_semantic_planner(options: dict, ctx: BuildContext):
    from imaginenav.planners.semantic import SemanticPlanner, SemanticPlannerConfig

    return SemanticPlanner(_config_of(SemanticPlannerConfig, options), category_table=ctx.category_table)


def _vlm_component_config(config_cls, options: dict):
    """``config_cls(vlm=VLMConfig(...), ...)``: the component's own fields, the rest for the client."""
    from imaginenav.vlm.client import VLMConfig

    own_fields = {f.name for f in dataclasses.fields(config_cls)} - {"vlm"}
    own = {k: v for k, v in options.items() if k in own_fields}
    client = {k: v for k, v in options.items() if k not in own_fields}
    return config_cls(vlm=_config_of(VLMConfig, client), **own)


def _build_vlm_planner(options: dict, ctx: BuildContext):
    from imaginenav.planners.vlm import VLMPlanner, VLMPlannerConfig

    return VLMPlanner(_vlm_component_config(VLMPlannerConfig, options))


def _build_random_planner(options: dict, ctx: BuildContext):
    from imaginenav.planners.random_planner import RandomPlanner

    return RandomPlanner(seed=options.get("seed", ctx.seed))


def _build_semantic_detector(options: dict, ctx: BuildContext):
    from imaginenav.detectors.semantic import SemanticDetector

    return SemanticDetector(category_table=ctx.category_table, **options)


def _build_vlm_detector(options: dict, ctx: BuildContext):
    from imaginenav.detectors.vlm import VLMDetector, VLMDetectorConfig

    return VLMDetector(_vlm_component_config(VLMDetectorConfig, options))


def _build_geometric(options: dict, ctx: BuildContext):
    from imaginenav.controllers.geometric import GeometricController, GeometricControllerConfig

    return GeometricController(_config_of(GeometricControllerConfig, options), camera_spec=ctx.camera_spec)


def _build_ver(options: dict, ctx: BuildContext):
    from imaginenav.controllers.ver import VERControllerConfig, VERPointNavController

    options = dict(options)
    if "checkpoint" not in options:
        raise ValueError("the ver controller needs --controller-opt checkpoint=PATH (a habitat-baselines PointNav checkpoint)")
    checkpoint = options.pop("checkpoint")
    device = options.pop("device", "cpu")
    options.setdefault("min_depth", ctx.camera_spec.min_depth)
    options.setdefault("max_depth", ctx.camera_spec.max_depth)
    return VERPointNavController(checkpoint, device=device, config=_config_of(VERControllerConfig, options))


def _build_builtin_env(config: RunConfig):
    from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv

    return BuiltinNavEnv(BuiltinEnvConfig(dataset_root=config.dataset_root, split=config.split, sim=config.sim, **config.env_options))


def _build_habitat_env(config: RunConfig):
    from imaginenav.envs.habitat.config import HabitatEnvConfig
    from imaginenav.envs.habitat.env import HabitatNavEnv

    return HabitatNavEnv(_config_of(HabitatEnvConfig, dict(config.env_options)))


# ------------------------------------------------------------------------------------ assembly
def _build(registry: Registry, spec: ComponentSpec, ctx: BuildContext):
    if spec.name in registry:
        return registry.resolve(spec.name)(dict(spec.options), ctx)
    component = registry.resolve(spec.name)(**spec.options)  # a user's module:Class
    if ctx.env is not None and callable(getattr(component, "bind", None)):
        component.bind(ctx.env)
    return component


def build_env(config: RunConfig):
    """The env adapter named by ``config.env``."""
    return ENVS.resolve(config.env)(config)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    try:
        import torch

        torch.manual_seed(seed)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def build_agent(config: RunConfig, env, *, target_name: str | None = None) -> ImagineNavAgent:
    """The ImagineNav agent with the components named in ``config``, for ``env``."""
    ctx = BuildContext(camera_spec=env.camera_spec, category_table=dict(env.category_table), seed=config.seed, env=env)
    proposer = _build(PROPOSERS, config.proposer, ctx)
    imagines = bool(getattr(proposer, "uses_imagination", True)) and config.agent.imagine
    synthesizer = _build(SYNTHESIZERS, config.synthesizer, ctx) if imagines else None
    planner = _build(PLANNERS, config.planner, ctx)
    if synthesizer is not None and not getattr(synthesizer, "has_semantics", False) and getattr(planner, "needs_semantics", False):
        raise ValueError(
            f"planner {config.planner.name!r} reads the imagined views' semantic channel, which synthesizer "
            f"{config.synthesizer.name!r} does not produce; choose the 'vlm' planner or a synthesizer with semantics"
        )
    detector = _build(DETECTORS, config.detector, ctx)
    controller = _build(CONTROLLERS, config.controller, ctx)
    agent_config = dataclasses.replace(config.agent, imagine=imagines, turn_angle_deg=config.sim.turn_angle_deg)
    if len(env.camera_spec.rig_headings) == 1:
        agent_config = dataclasses.replace(agent_config, panorama="turn")
    names = {v: k for k, v in env.category_table.items()}
    return ImagineNavAgent(
        agent_config,
        env.camera_spec,
        proposer=proposer,
        synthesizer=synthesizer,
        planner=planner,
        detector=detector,
        controller=controller,
        target_name=target_name,
        category_names=names,
    )


# ------------------------------------------------------------------------------------ CLI glue
def _parse_opts(pairs: list[str] | None) -> dict[str, Any]:
    """``key=value`` pairs; values parsed as JSON where they are JSON (numbers, true, lists), else text."""
    out: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"expected key=value, got {pair!r}")
        try:
            out[key.replace("-", "_")] = json.loads(value)
        except json.JSONDecodeError:
            out[key.replace("-", "_")] = value
    return out


def add_component_arguments(p: argparse.ArgumentParser) -> None:
    """The flags shared by ``run`` and ``eval``: dataset, components by name, their options."""
    p.add_argument("--dataset", default="data/builtin", help="built-in dataset folder")
    p.add_argument("--split", default="val")
    p.add_argument("--env", default="builtin", help=f"env adapter: {', '.join(ENVS.names())}")
    p.add_argument("--env-opt", action="append", metavar="KEY=VALUE", help="env adapter option (repeatable)")
    for kind, registry, default in (
        ("proposer", PROPOSERS, "where2imagine"),
        ("synthesizer", SYNTHESIZERS, "warp"),
        ("planner", PLANNERS, "semantic"),
        ("detector", DETECTORS, "semantic"),
        ("controller", CONTROLLERS, "geometric"),
    ):
        p.add_argument(f"--{kind}", default=default, help=f"{', '.join(registry.names())}, or package.module:Class")
        p.add_argument(f"--{kind}-opt", action="append", metavar="KEY=VALUE", help=f"{kind} option (repeatable)")
    p.add_argument("--panorama", choices=["rig", "turn"], default="rig", help="six-camera rig, or one camera turning")
    p.add_argument("--resolution", type=int, nargs=2, metavar=("W", "H"), default=None)
    p.add_argument("--vlm-base-url", default=None, help="OpenAI-compatible server, e.g. http://127.0.0.1:8000/v1")
    p.add_argument("--vlm-model", default=None, help="model name, e.g. gpt-4o-mini")
    p.add_argument("--vlm-api-key-env", default=None, help="environment variable holding the API key")
    p.add_argument("--seed", type=int, default=0)


def config_from_args(args) -> RunConfig:
    sim = _default_sim()
    if args.panorama == "turn":
        sim.sensor.rig_headings_deg = (0.0,)
    if args.resolution:
        sim.sensor.width, sim.sensor.height = args.resolution
    vlm: dict[str, Any] = {}
    for key, attr in (("base_url", "vlm_base_url"), ("model", "vlm_model"), ("api_key_env", "vlm_api_key_env")):
        if getattr(args, attr, None):
            vlm[key] = getattr(args, attr)
    specs = {}
    for kind in ("proposer", "synthesizer", "planner", "detector", "controller"):
        options = _parse_opts(getattr(args, f"{kind}_opt"))
        name = getattr(args, kind)
        if name == "vlm":
            options = {**vlm, **options}
        specs[kind] = ComponentSpec(name, options)
    if getattr(args, "max_steps", None):
        sim.max_steps = int(args.max_steps)
    for kind, registry in (("proposer", PROPOSERS), ("synthesizer", SYNTHESIZERS), ("planner", PLANNERS), ("detector", DETECTORS), ("controller", CONTROLLERS)):
        if specs[kind].name not in registry and ":" not in specs[kind].name:
            registry.resolve(specs[kind].name)  # fail now, naming the choices, before any env is built
    return RunConfig(
        env=args.env,
        env_options=_parse_opts(args.env_opt),
        dataset_root=args.dataset,
        split=args.split,
        sim=sim,
        agent=ImagineNavAgentConfig(panorama=args.panorama),
        seed=args.seed,
        **specs,
    )


def checkpoint_hashes(agent) -> dict[str, str]:
    from imaginenav.eval.runinfo import file_sha256

    out = {}
    for part in (agent.proposer, agent.controller):
        path = getattr(part, "checkpoint_path", None)
        if path is not None and Path(path).exists():
            out[type(part).__name__] = file_sha256(path)
    return out


def run_episode(config: RunConfig, *, env=None, episode_id: str | None = None, goal: str | None = None, record_images: bool = True) -> dict[str, Any]:
    """Run one episode; returns metrics, the agent (with its history) and the env."""
    seed_everything(config.seed)
    own_env = env is None
    env = env if env is not None else build_env(config)
    if episode_id is None:
        episodes = env.episodes_with_goal(goal) if goal is not None and hasattr(env, "episodes_with_goal") else env.episodes
        episode_id = str(episodes[random.Random(config.seed).randrange(len(episodes))].episode_id)
    if goal is not None:
        obs = env.reset(episode_id=episode_id, goal=goal) if _accepts_goal(env) else None
        if obs is None:
            raise ValueError(f"env {config.env!r} cannot change an episode's goal")
    else:
        obs = env.reset(episode_id=episode_id)
    cfg = dataclasses.replace(config, agent=dataclasses.replace(config.agent, record_images=record_images))
    agent = build_agent(cfg, env, target_name=env.current_episode.object_category)
    agent.reset()
    while not env.episode_over:
        obs = env.step(agent.act(obs))
    metrics = env.get_metrics()
    result = {"metrics": metrics, "agent": agent, "env": env}
    if own_env:
        result["close"] = env.close
    return result


def _accepts_goal(env) -> bool:
    import inspect

    return "goal" in inspect.signature(env.reset).parameters


def run_episode_to_folder(config: RunConfig, *, episode_id: str | None = None, goal: str | None = None, out_dir: Path | None = None) -> dict[str, Any]:
    """``imaginenav run``: one episode and its run folder."""
    from imaginenav.eval.runinfo import git_revision
    from imaginenav.runs.episode_report import write_episode_folder

    result = run_episode(config, episode_id=episode_id, goal=goal)
    env, agent, metrics = result["env"], result["agent"], result["metrics"]
    folder = Path(out_dir) if out_dir is not None else Path(config.runs_dir) / config.run_name(str(metrics["episode_id"]))
    record = {
        "config": config.to_dict(),
        "seeds": {"run": config.seed},
        "git_revision": git_revision(),
        "checkpoints": checkpoint_hashes(agent),
        "episode_id": metrics["episode_id"],
    }
    write_episode_folder(
        folder, metrics=metrics, history=agent.history, events=agent.events, env=env, run_record=record, target=metrics["object_category"]
    )
    if "close" in result:
        result["close"]()
    return {"metrics": metrics, "folder": folder}


def run_demo(out_dir: Path, dataset_root: Path, shortest_path: bool = False) -> dict[str, Any]:
    """``imaginenav demo``: a small built-in dataset (made once) and one episode with the defaults."""
    from imaginenav.world.dataset import make_dataset

    if not (Path(dataset_root) / "val" / "val.json.gz").exists():
        logger.info("making the demo dataset in %s", dataset_root)
        make_dataset(Path(dataset_root), split="val", num_houses=3, episodes_per_house=4, seed=0)
    config = RunConfig(dataset_root=str(dataset_root), split="val")
    if shortest_path:
        return _run_shortest_path_demo(config, out_dir)
    return run_episode_to_folder(config, episode_id=None, out_dir=out_dir)


def _run_shortest_path_demo(config: RunConfig, out_dir: Path) -> dict[str, Any]:
    from imaginenav.agents.baselines import ShortestPathOracleAgent
    from imaginenav.runs.episode_report import write_episode_folder

    env = build_env(config)
    obs = env.reset()
    agent = ShortestPathOracleAgent(env)
    agent.reset()
    frames = []
    while not env.episode_over:
        frames.append(obs["rgb"])
        obs = env.step(agent.act(obs))
    metrics = env.get_metrics()
    write_episode_folder(out_dir, metrics=metrics, history=[], events=[], env=env, target=metrics["object_category"])
    _save_frames(out_dir / "frames", frames)
    env.close()
    return {"metrics": metrics, "folder": out_dir}


def _save_frames(folder: Path, frames: list[np.ndarray], every: int = 4) -> None:
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    for i, frame in enumerate(frames[::every]):
        Image.fromarray(frame).save(folder / f"frame_{i * every:03d}.png")
