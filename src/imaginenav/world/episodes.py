"""ObjectNav episodes in habitat-lab's dataset format, and their generator for built-in scenes.

The old import path for what now lives in three modules: ``world.episode_schema`` (episodes, goals,
datasets, the dataset errors, ``scene_basename`` and ``goals_key``), ``world.episode_io``
(``write_dataset``, ``read_dataset``) and ``world.episode_generation`` (``EpisodeGenerationConfig``
and the generator). New code imports from those; this module only re-exports them.
"""

from __future__ import annotations

from imaginenav.world.episode_generation import (
    DECIMALS,
    EpisodeGenerationConfig,
    EpisodeGenerationError,
    build_goals_by_category,
    generate_episodes,
    generate_scene_dataset,
)
from imaginenav.world.episode_io import read_dataset, write_dataset
from imaginenav.world.episode_schema import (
    AgentState,
    DatasetError,
    DatasetFormatError,
    DatasetNotFoundError,
    DatasetWriteError,
    ObjectGoal,
    ObjectNavDataset,
    ObjectNavEpisode,
    ObjectViewLocation,
    UnknownEpisodeError,
    UnknownGoalError,
    goals_key,
    scene_basename,
)

__all__ = [
    "AgentState",
    "ObjectViewLocation",
    "ObjectGoal",
    "ObjectNavEpisode",
    "ObjectNavDataset",
    "DatasetError",
    "DatasetFormatError",
    "DatasetNotFoundError",
    "DatasetWriteError",
    "UnknownGoalError",
    "UnknownEpisodeError",
    "EpisodeGenerationError",
    "EpisodeGenerationConfig",
    "DECIMALS",
    "write_dataset",
    "read_dataset",
    "build_goals_by_category",
    "generate_episodes",
    "generate_scene_dataset",
    "scene_basename",
    "goals_key",
]
