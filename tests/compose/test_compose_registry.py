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
