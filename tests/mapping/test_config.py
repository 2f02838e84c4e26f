"""Mapping's configs: defaults from the body constants, and nested configs given as mappings."""

from __future__ import annotations

import dataclasses

import pytest

from imaginenav.core.body import AGENT_RADIUS, FORWARD_STEP
from imaginenav.mapping.config import (
    MapGridConfig,
    PathCostConfig,
    SteeringConfig,
    config_from,
)


def test_defaults_read_the_body_constants() -> None:
    assert MapGridConfig().agent_radius == AGENT_RADIUS
    assert SteeringConfig().forward_step == FORWARD_STEP


def test_config_from_a_mapping_keeps_the_callers_defaults() -> None:
    def caller_default() -> MapGridConfig:
        return MapGridConfig(pixel_stride=4, collision_weight=5)

    grid = config_from({"cell_size": 0.1}, caller_default)
    assert grid == MapGridConfig(cell_size=0.1, pixel_stride=4, collision_weight=5)
    given = PathCostConfig(soft_cost=1.0)
    assert config_from(given, PathCostConfig) is given
    with pytest.raises(TypeError):
        config_from({"no_such_field": 1}, SteeringConfig)


def test_configs_round_trip_through_asdict() -> None:
    grid = MapGridConfig(cell_size=0.1)
    assert config_from(dataclasses.asdict(grid), MapGridConfig) == grid
