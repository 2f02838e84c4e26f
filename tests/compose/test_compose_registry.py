"""The registries: every entry resolves to a builder at the end of its component's own module; the
kinds table is the one source of the component defaults; missing dependencies name what to install."""

from __future__ import annotations

import dataclasses
import inspect
import sys

import pytest

from imaginenav.compose.config import RunConfig
from imaginenav.compose.options import RunOptions
from imaginenav.compose.registry import (
    AGENTS,
    COMPONENT_KINDS,
    CONTROLLERS,
    DETECTORS,
    ENVS,
    PLANNERS,
    PROPOSERS,
    SYNTHESIZERS,
    component_kind,
)
from imaginenav.core.registry import MissingDependencyError, UnknownComponentError

BANNER = "# -- building from options (compose registry entry) --"
PACKAGES = {
    "proposers": PROPOSERS,
    "synthesizers": SYNTHESIZERS,
    "planners": PLANNERS,
    "detectors": DETECTORS,
    "controllers": CONTROLLERS,
    "envs": ENVS,
    "agents": AGENTS,
}
ENTRIES = [(package, registry, name) for package, registry in PACKAGES.items() for name in registry.names()]


@pytest.mark.parametrize(("package", "registry", "name"), ENTRIES, ids=[f"{r.kind}:{n}" for _, r, n in ENTRIES])
def test_entry_resolves_to_a_builder_at_the_end_of_its_components_module(package, registry, name):
    builder = registry.resolve(name)
    assert callable(builder) and builder.__name__.startswith("build_")
    assert builder.__module__.startswith(f"imaginenav.{package}."), builder.__module__
    module = sys.modules[builder.__module__]
    source = inspect.getsource(module)
    assert source.count(BANNER) == 1
    banner_line = source[: source.index(BANNER)].count("\n") + 1
    assert inspect.getsourcelines(builder)[1] > banner_line, "the builder sits in the module's tail section"


@pytest.mark.parametrize("registry", list(PACKAGES.values()), ids=list(PACKAGES))
def test_unknown_name_is_a_one_line_error_naming_the_choices(registry):
    with pytest.raises(UnknownComponentError) as info:
        registry.resolve("nope")
    message = str(info.value)
    assert "\n" not in message and f"unknown {registry.kind} 'nope'" in message
    assert all(name in message for name in registry.names())


def test_missing_optional_dependency_shows_the_install_hint(monkeypatch):
    # The vlm planner's module imports the VLM client; without it the entry says what to install.
    monkeypatch.delitem(sys.modules, "imaginenav.planners.vlm", raising=False)
    monkeypatch.setitem(sys.modules, "imaginenav.vlm.client", None)
    with pytest.raises(MissingDependencyError) as info:
        PLANNERS.resolve("vlm")
    message = str(info.value)
    assert "\n" not in message and "planner 'vlm'" in message and "install openai" in message


def test_user_module_class_resolves_without_registration():
    assert PLANNERS.resolve("imaginenav.planners.random_planner:RandomPlanner").__name__ == "RandomPlanner"


def test_the_kinds_table_is_the_source_of_every_component_default():
    assert [k.name for k in COMPONENT_KINDS] == ["proposer", "synthesizer", "planner", "detector", "controller"]
    config, options = RunConfig(), RunOptions()
    for kind in COMPONENT_KINDS:
        assert kind.default in kind.registry
        assert config.component(kind.name).name == kind.default
        assert options.component_name(kind.name) == kind.default
        assert component_kind(kind.name) is kind
    option_fields = {f.name for f in dataclasses.fields(RunOptions)}
    assert {k.name for k in COMPONENT_KINDS} <= option_fields


# ------------------------------------------------------------------------- options checked before building
def _builder_refusal(registry, name, options):
    """What entry ``name``'s builder raises for ``options`` (every builder checks its options before
    it builds anything, so the context below is never used for more than reading its fields)."""
    from types import SimpleNamespace

    from imaginenav.core.build import BuildContext
    from imaginenav.core.errors import UnknownOptionError
    from imaginenav.core.observations import CameraSpec
    from imaginenav.core.types import Intrinsics
    from imaginenav.world.config import SimConfig

    builder = registry.resolve(name)
    if registry is ENVS:
        call = lambda: builder(options, dataset_root="nowhere", split="val", sim=SimConfig())  # noqa: E731
    else:
        parts = {kind.name: object() for kind in COMPONENT_KINDS}
        spec = CameraSpec(Intrinsics.from_hfov(32, 32, 79.0))
        ctx = BuildContext(spec, {"bed": 2}, seed=0, env=SimpleNamespace(max_steps=7), parts=parts, target_name="bed")
        call = lambda: builder(options, ctx)  # noqa: E731
    with pytest.raises(UnknownOptionError) as info:
        call()
    return info.value


REQUIRED = {("controller", "ver"): {"checkpoint": "unused.pth"}}
"""Options an entry's builder needs before it reads the rest."""


@pytest.mark.parametrize(("package", "registry", "name"), ENTRIES, ids=[f"{r.kind}:{n}" for _, r, n in ENTRIES])
def test_every_entry_names_the_options_its_builder_takes(package, registry, name):
    """The entry's OptionSchema (checked before anything is built) and the builder agree: the
    builder refuses a key the schema refuses, and takes every key the schema names."""
    from imaginenav.core.errors import UnknownOptionError

    schema = registry.option_schema(name)
    assert schema is not None, f"{registry.kind} {name!r} declares no OptionSchema"
    names = schema.names()
    assert names is not None, f"{registry.kind} {name!r}: its schema takes any option"
    required = REQUIRED.get((registry.kind, name), {})
    with pytest.raises(UnknownOptionError) as checked:
        registry.check_options(name, {**required, "no_such_option": 1})
    assert checked.value.unknown == ["no_such_option"] and checked.value.known == names
    assert registry.kind in str(checked.value) and name in str(checked.value)
    refusal = _builder_refusal(registry, name, {**required, "no_such_option": 1})
    assert refusal.unknown == ["no_such_option"]
    assert set(refusal.known) <= set(names), f"the builder takes {sorted(set(refusal.known) - set(names))}, the schema not"
    for option in names:
        refusal = _builder_refusal(registry, name, {**required, option: "unused", "no_such_option": 1})
        assert refusal.unknown == ["no_such_option"], f"the builder refuses {option!r}, which the schema names"
        registry.check_options(name, {**required, option: "unused"})  # the schema takes it too


def test_a_users_component_is_checked_against_its_keywords_and_its_module_must_exist():
    from imaginenav.core.errors import InputError, UnknownOptionError

    PLANNERS.check_options("imaginenav.planners.random_planner:RandomPlanner", {"seed": 3})
    with pytest.raises(UnknownOptionError, match=r"unknown option\(s\) \['foo'\] .*known: \['seed'\]"):
        PLANNERS.check_options("imaginenav.planners.random_planner:RandomPlanner", {"foo": 1}, flag="--planner-opt")
    with pytest.raises(InputError, match="there is no module 'no_such_package'"):
        PLANNERS.check_options("no_such_package.planners:Planner", {})
    with pytest.raises(InputError, match="has no attribute 'Nope'"):
        PLANNERS.check_options("imaginenav.planners.random_planner:Nope", {})
