"""The training configs are written out without torch: their copies of the model's constants agree."""

from __future__ import annotations

import typing

from imaginenav.training.config import Backbone, TrainConfig
from imaginenav.where2imagine.model import BACKBONES, DEFAULT_INPUT_SIZE


def test_config_constants_match_the_model():
    assert typing.get_args(Backbone) == BACKBONES
    assert TrainConfig().input_size == DEFAULT_INPUT_SIZE
