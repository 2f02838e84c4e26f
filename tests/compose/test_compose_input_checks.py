"""Bad input at the door: one-line errors naming the flag or option, before anything runs."""

from __future__ import annotations

import pytest

from imaginenav.compose.build import NotAComponentError, build_component
from imaginenav.compose.config import ComponentSpec, sim_for
from imaginenav.compose.registry import PLANNERS, PROPOSERS, SYNTHESIZERS
from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.observations import CameraSpec
from imaginenav.core.protocols import Planner, ViewSynthesizer, WaypointProposer
from imaginenav.core.types import Intrinsics

CTX = BuildContext(camera_spec=CameraSpec(Intrinsics.from_hfov(32, 32, 79.0)), category_table={"bed": 2}, seed=0)


@pytest.mark.parametrize(
    ("kwargs", "flag"),
    [
        ({"max_steps": 0}, "--max-steps"),
        ({"max_steps": -5}, "--max-steps"),
        ({"resolution": (20000, 20000)}, "--resolution"),
        ({"resolution": (0, 64)}, "--resolution"),
    ],
)
def test_steps_and_sizes_are_validated(kwargs, flag):
    with pytest.raises(ValueError, match=flag):
        sim_for(**kwargs)


def test_valid_steps_and_sizes_are_kept():
    sim = sim_for(resolution=(64, 48), max_steps=1)
    assert (sim.sensor.width, sim.sensor.height, sim.max_steps) == (64, 48, 1)
    assert sim_for().max_steps == 500


@pytest.mark.parametrize(
    ("registry", "name", "protocol"),
    [(PROPOSERS, "uniform", WaypointProposer), (SYNTHESIZERS, "remote", ViewSynthesizer), (PLANNERS, "random", Planner)],
)
def test_unknown_component_options_are_named_with_the_known_ones(registry, name, protocol):
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['foo'\] for .*; known: \[") as err:
        build_component(registry, ComponentSpec(name, {"foo": 1}), CTX, protocol)
    assert "\n" not in str(err.value)


def test_an_option_the_builder_sets_itself_is_refused():
    with pytest.raises(ValueError, match="camera_height"):
        build_component(PROPOSERS, ComponentSpec("uniform", {"camera_height": 2.0}), CTX, WaypointProposer)


def test_a_plugin_that_is_not_a_component_is_a_one_line_value_error():
    with pytest.raises(NotAComponentError, match=r"planner 'os:getcwd' \(str\) does not implement Planner") as err:
        build_component(PLANNERS, ComponentSpec("os:getcwd"), CTX, Planner)
    assert isinstance(err.value, ValueError)


def test_keyword_options_passes_through_functions_with_var_keywords():
    def anything(**kwargs):
        return kwargs

    assert keyword_options(anything, {"x": 1}) == {"x": 1}
