"""The paper's methods by name (table 1's baselines, table 2's ablations) and the config of a job.

A method is a :class:`MethodConfig`: an agent (``imaginenav`` | ``fbe`` | ``random`` | a user's
``module:Class``) and the components it is built from; :class:`JobConfig` is what every job of an
evaluation carries (the method, the dataset, the sensors). Both are typed, and both turn into the
plain JSON of ``EpisodeJob.config`` and back: that JSON is what a results row's ``config_sha256``
fingerprints, so its keys are written exactly as earlier runs wrote them (fields not set are left
out), and a run resumes on results files written before. ``*-vlm`` variants use the ``vlm``
planner and are only offered when a VLM endpoint is configured.

Table 2 of the paper (Imagination / Where2Imagine / NVS):

=====================  ===========  =============  ===========================
method                 imagination  where2imagine  views
=====================  ===========  =============  ===========================
``no-imagination``     no           no             current views, 2 m along
``uniform-oracle``     yes          no             true render at 2 m
``imaginenav-oracle``  yes          yes            true render (ImagineNav-Oracle)
``uniform-warp``       yes          no             synthesized (``warp``) at 2 m
``imaginenav``         yes          yes            synthesized (``warp``)
=====================  ===========  =============  ===========================

Perception (``core.perception``): ``<method>-oracle-perception`` pins the ground truth (the
``semantic`` detector, the semantic planner reading warped labels), ``<method>-learned-perception``
the segmentation model (the ``learned`` detector, the planner reading imagined RGB through the
model, the warp synthesizer carrying no labels); an unsuffixed method has
``core.perception.DEFAULT_PERCEPTION`` (the learned model's, written out in the JSON). The suffix goes
last: ``imaginenav-vlm-learned-perception``. Rows written when the default was the oracle's carry
plain names; ``imaginenav eval --adopt-oracle-rows`` relabels them (:func:`legacy_oracle_job_config`).

Sensing (``core.observations``): every method reads the forward camera on each step and the whole
rig at a panorama, except ``fbe``, the frontier baseline as it always ran (every camera on every
step; ``fbe-forward`` is FBE under the common contract).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from imaginenav.agents.memory import MEMORY_AGENT_OPTIONS, MEMORY_KINDS
from imaginenav.compose.config import AGENT_SWITCHES, ComponentSpec, RunConfig, imaginenav_config_for, sim_for
from imaginenav.compose.options import UnusedFlagError
from imaginenav.compose.registry import COMPONENT_KINDS, component_kind
from imaginenav.core.errors import OptionError, UnknownOptionError
from imaginenav.core.perception import (
    DEFAULT_PERCEPTION,
    PERCEPTION_DETECTOR,
    PERCEPTION_PLANNER_SEMANTICS,
    PERCEPTION_SUFFIXES,
    PERCEPTIONS,
    split_perception_suffix,
)

__all__ = [
    "MethodConfig",
    "JobConfig",
    "BASE_METHODS",
    "TABLE2_METHODS",
    "TABLE1_METHODS",
    "resolve_methods",
    "with_perception",
    "PERCEPTION_SUFFIXES",
    "override_options",
    "legacy_oracle_job_config",
    "UnknownMethodError",
]


class UnknownMethodError(OptionError, KeyError):
    """A method name ``--methods`` cannot resolve (not one of :data:`BASE_METHODS`, or a ``-vlm``
    variant of a method without a planner)."""


def _from_mapping(cls: type, data: Mapping[str, Any], what: str) -> dict[str, Any]:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise UnknownOptionError(
            f"unknown key(s) {unknown} in {what}; known: {sorted(names)}", unknown=unknown, known=sorted(names)
        )
    return dict(data)


@dataclass
class MethodConfig:
    """One method of an evaluation: an agent and the components it is built from, by name.

    A component left None is not part of the method (the agent gets none of that kind); options
    left None were not given (and are not in the JSON form)."""

    agent: str = "imaginenav"
    """imaginenav | fbe | random, or a user's package.module:Class."""
    proposer: str | None = None
    proposer_options: dict[str, Any] | None = None
    synthesizer: str | None = None
    synthesizer_options: dict[str, Any] | None = None
    planner: str | None = None
    planner_options: dict[str, Any] | None = None
    detector: str | None = None
    detector_options: dict[str, Any] | None = None
    controller: str | None = None
    controller_options: dict[str, Any] | None = None
    agent_options: dict[str, Any] | None = None
    """Options of the agent (fbe: FBEAgentConfig fields; module:Class: its keyword arguments)."""

    def component(self, kind: str) -> ComponentSpec | None:
        """The spec of component kind ``kind``, None where the method has none."""
        name = getattr(self, component_kind(kind).name)
        if name is None:
            return None
        return ComponentSpec(name, dict(getattr(self, f"{kind}_options") or {}))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: the fields that are set."""
        return {k: copy.deepcopy(v) for k, v in dataclasses.asdict(self).items() if v is not None}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MethodConfig:
        return cls(**copy.deepcopy(_from_mapping(cls, data, "a method config")))


def _imaginenav_variant(proposer: str, synthesizer: str, proposer_options: dict[str, Any] | None = None) -> MethodConfig:
    """The ImagineNav agent with the default components but this proposer and synthesizer."""
    names: dict[str, Any] = {kind.name: kind.default for kind in COMPONENT_KINDS}
    names.update(proposer=proposer, synthesizer=synthesizer)
    return MethodConfig(agent="imaginenav", proposer_options=proposer_options, **names)


BASE_METHODS: dict[str, MethodConfig] = {
    "random": MethodConfig(agent="random"),
    "fbe": MethodConfig(agent="fbe", detector=PERCEPTION_DETECTOR[DEFAULT_PERCEPTION]),  # FBEAgentConfig's default sensing: 'rig'
    "fbe-forward": MethodConfig(
        agent="fbe", detector=PERCEPTION_DETECTOR[DEFAULT_PERCEPTION], agent_options={"sensing": "forward"}
    ),
    "no-imagination": _imaginenav_variant("none", "warp"),
    "uniform-oracle": _imaginenav_variant("uniform", "oracle"),
    "imaginenav-oracle": _imaginenav_variant("where2imagine", "oracle"),
    "uniform-warp": _imaginenav_variant("uniform", "warp"),
    "imaginenav": _imaginenav_variant("where2imagine", "warp"),
    # Ours, not the paper's: every proposer pulls a proposal back to where its view's depth shows free
    # space (proposers.common.pull_back_to_free). These rows measure the methods without it.
    "uniform-warp-no-pullback": _imaginenav_variant("uniform", "warp", {"pull_back": False}),
    "imaginenav-no-pullback": _imaginenav_variant("where2imagine", "warp", {"pull_back": False}),
}
TABLE1_METHODS = ("random", "fbe", "imaginenav", "imaginenav-oracle")
TABLE2_METHODS = ("no-imagination", "uniform-oracle", "imaginenav-oracle", "uniform-warp", "imaginenav")


MEMORY_SUFFIXES: dict[str, str] = {f"-memory-{m}": m for m in MEMORY_KINDS}
"""Method-name suffix -> the ImagineNav agent's memory (``ImagineNavAgentConfig.memory``):
``imaginenav-memory-none``, ``imaginenav`` (the default, ``revisit``), ``imaginenav-memory-keyframes``
(with the stop check, ``confirm_stop``); before a perception suffix."""


def with_perception(method: MethodConfig, perception: str) -> MethodConfig:
    """``method`` reading ``perception`` (``"learned"`` | ``"oracle"``): its detector (if it has
    one) is that perception's, its semantic planner reads labels or runs the model; with learned
    perception a warp synthesizer carries no labels (nothing may read them)."""
    if perception not in PERCEPTIONS:
        raise OptionError(f"unknown perception {perception!r}; choose from {', '.join(PERCEPTIONS)}")
    changes: dict[str, Any] = {}
    if method.detector is not None:
        changes.update(detector=PERCEPTION_DETECTOR[perception], detector_options=None)
    if method.planner == "semantic":
        changes["planner_options"] = {**(method.planner_options or {}), "semantics": PERCEPTION_PLANNER_SEMANTICS[perception]}
    if method.synthesizer == "warp":
        options = dict(method.synthesizer_options or {})
        if perception == "learned":
            options["carry_labels"] = False
        else:
            options.pop("carry_labels", None)
        changes["synthesizer_options"] = options or None
    return dataclasses.replace(method, **changes)


def legacy_oracle_job_config(job_config: Mapping[str, Any]) -> dict[str, Any]:
    """The JSON an ``<m>-oracle-perception`` job had when it was written as plain ``<m>``, before the
    perception was named (the default was the oracle's, and the semantic planner's ``semantics``
    key was left out): the same config without that key. ``imaginenav eval --adopt-oracle-rows``
    renames such rows by it."""
    legacy = copy.deepcopy(dict(job_config))
    method = dict(legacy.get("method") or {})
    options = dict(method.get("planner_options") or {})
    if method.get("planner") == "semantic" and options.get("semantics") == PERCEPTION_PLANNER_SEMANTICS["oracle"]:
        options.pop("semantics")
        if options:
            method["planner_options"] = options
        else:
            method.pop("planner_options", None)
    legacy["method"] = method
    return legacy


def resolve_methods(
    names: Sequence[str], *, vlm: Mapping[str, Any] | None = None, overrides: Mapping[str, Any] | None = None
) -> dict[str, MethodConfig]:
    """Method name -> its config. ``name-vlm`` is ``name`` with the VLM planner (needs ``vlm``);
    ``overrides`` replaces fields of every method."""
    out: dict[str, MethodConfig] = {}
    for name in names:
        memory = None
        stem, perception = split_perception_suffix(name)
        for suffix, kind in MEMORY_SUFFIXES.items():
            if stem.endswith(suffix):
                stem, memory = stem[: -len(suffix)], kind
        base_name = stem[: -len("-vlm")] if stem.endswith("-vlm") else stem
        if base_name not in BASE_METHODS:
            raise UnknownMethodError(
                f"unknown method {name!r}; choose from: {', '.join(BASE_METHODS)} (and <name>-vlm for ImagineNav "
                f"variants; a suffix {' or '.join(PERCEPTION_SUFFIXES)} pins the perception, "
                f"{' | '.join(MEMORY_SUFFIXES)} the memory)"
            )
        method = copy.deepcopy(BASE_METHODS[base_name])
        if perception is None and DEFAULT_PERCEPTION != "oracle":
            perception = DEFAULT_PERCEPTION  # explicit in the JSON once the default is not the oracle's
        if stem.endswith("-vlm"):
            if method.agent != "imaginenav":
                raise UnknownMethodError(f"method {name!r}: only ImagineNav variants have a VLM planner")
            if not vlm:
                raise OptionError(f"method {name!r} needs a VLM endpoint (--vlm-base-url / --vlm-model)")
            method = dataclasses.replace(method, planner="vlm", planner_options=dict(vlm))
        if memory is not None:
            if method.agent != "imaginenav":
                raise UnknownMethodError(f"method {name!r}: only ImagineNav variants have a memory to choose")
            method = dataclasses.replace(method, agent_options={**(method.agent_options or {}), **MEMORY_AGENT_OPTIONS[memory]})
        if perception is not None:
            method = with_perception(method, perception)
        out[name] = dataclasses.replace(method, **dict(overrides or {}))
    return out


def override_options(
    methods: Mapping[str, MethodConfig],
    component_options: Mapping[str, Mapping[str, Any]] | None = None,
    agent_options: Mapping[str, Any] | None = None,
) -> dict[str, MethodConfig]:
    """``methods`` with ``component_options[kind]`` merged into the options of every method that has
    a component of that kind, and ``agent_options`` into those of every method whose agent is not
    ImagineNav, and of the ImagineNav ones where every key is one of its switches (the given keys win). Options that no method takes are refused, naming the flag
    (``--planner-opt`` for ``--methods random,fbe``), rather than dropped."""
    out = dict(methods)
    for kind, options in (component_options or {}).items():
        if not options:
            continue
        takers = [name for name, m in out.items() if getattr(m, component_kind(kind).name) is not None]
        if not takers:
            raise UnusedFlagError(f"--{kind}-opt: none of the methods ({', '.join(out)}) has a {kind}; leave --{kind}-opt out")
        for name in takers:
            merged = {**(getattr(out[name], f"{kind}_options") or {}), **copy.deepcopy(dict(options))}
            change: dict[str, Any] = {f"{kind}_options": merged}
            out[name] = dataclasses.replace(out[name], **change)
    if agent_options:
        # ImagineNav methods take the keys that are its switches (compose.config.AGENT_SWITCHES); other agents all.
        switches = set(AGENT_SWITCHES)
        takers = [name for name, m in out.items() if m.agent != "imaginenav" or set(agent_options) <= switches]
        if not takers:
            raise UnusedFlagError(
                f"--agent-opt {sorted(agent_options)}: the methods ({', '.join(out)}) all use the imaginenav agent, "
                f"whose --agent-opt are its switches {sorted(switches)}"
            )
        for name in takers:
            merged = {**(out[name].agent_options or {}), **copy.deepcopy(dict(agent_options))}
            out[name] = dataclasses.replace(out[name], agent_options=merged)
    return out


@dataclass
class JobConfig:
    """What every job of an evaluation carries: the method, the dataset and env, the sensors."""

    method: MethodConfig
    """The method the job runs."""
    dataset_root: str
    """Built-in dataset folder."""
    env: str = "builtin"
    """Env adapter by name."""
    env_options: dict[str, Any] = field(default_factory=dict)
    """Options of the env adapter."""
    resolution: tuple[int, int] | None = None
    """Image width and height (None: the default)."""
    panorama: str = "rig"
    """'rig' or 'turn'."""
    max_steps: int | None = None
    """Episode step limit (None: the default)."""
    run_folders: str | None = None
    """Folder of a run folder per episode (None: none written; then also no images recorded)."""

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``EpisodeJob.config``): these keys, ``run_folders`` only when set."""
        out: dict[str, Any] = {
            "dataset_root": self.dataset_root,
            "env": self.env,
            "env_options": copy.deepcopy(self.env_options),
            "resolution": list(self.resolution) if self.resolution is not None else None,
            "panorama": self.panorama,
            "max_steps": self.max_steps,
        }
        if self.run_folders is not None:
            out["run_folders"] = self.run_folders
        out["method"] = self.method.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> JobConfig:
        """From the JSON form; keys other than ``method`` and ``dataset_root`` may be missing."""
        data = _from_mapping(cls, data, "a job config")
        resolution = data.get("resolution")
        return cls(
            method=MethodConfig.from_dict(data["method"]),
            dataset_root=str(data["dataset_root"]),
            env=data.get("env") or "builtin",
            env_options=copy.deepcopy(dict(data.get("env_options") or {})),
            resolution=(int(resolution[0]), int(resolution[1])) if resolution else None,
            panorama=data.get("panorama") or "rig",
            max_steps=data.get("max_steps"),
            run_folders=data.get("run_folders"),
        )

    def run_config(self, *, split: str, seed: int) -> RunConfig:
        """The run config of one episode of this job (its split and seed are the job's)."""
        specs: dict[str, Any] = {kind.name: self.method.component(kind.name) for kind in COMPONENT_KINDS}
        imaginenav = self.method.agent == "imaginenav"  # its agent_options are switches of its loop config
        return RunConfig(
            env=self.env,
            env_options=copy.deepcopy(self.env_options),
            dataset_root=self.dataset_root,
            split=split,
            sim=sim_for(resolution=self.resolution, panorama=self.panorama, max_steps=self.max_steps),
            agent=imaginenav_config_for(
                panorama=self.panorama,
                record_images=bool(self.run_folders),
                switches=self.method.agent_options if imaginenav else None,
            ),
            agent_name=self.method.agent,
            agent_options={} if imaginenav else dict(self.method.agent_options or {}),
            seed=seed,
            **specs,
        )
