"""The segmentation network: shapes, inputs, config round trip."""

from __future__ import annotations

import pytest
import torch

from imaginenav.perception.model import SegmentationNet


def test_logits_have_one_channel_per_class_at_the_input_size(tiny_net) -> None:
    logits = tiny_net(torch.rand(2, 3, 32, 32))
    assert logits.shape == (2, 4, 32, 32)
    assert tiny_net.num_classes == 4 and tiny_net.class_names[0] == "none"


def test_rgbd_takes_four_channels_and_refuses_three() -> None:
    net = SegmentationNet(["none", "chair"], use_depth=True, input_size=32).eval()
    assert net(torch.rand(1, 4, 32, 32)).shape == (1, 2, 32, 32)
    with pytest.raises(ValueError, match="expected"):
        net(torch.rand(1, 3, 32, 32))


def test_config_rebuilds_the_same_network(tiny_net) -> None:
    rebuilt = SegmentationNet.from_config(tiny_net.config())
    rebuilt.load_state_dict(tiny_net.state_dict())
    x = torch.rand(1, 3, 32, 32)
    assert torch.equal(rebuilt.eval()(x), tiny_net(x))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"class_names": ["chair"]}, "start with 'none'"),
        ({"class_names": ["none", "a", "a"]}, "unique"),
        ({"class_names": ["none", "a"], "input_size": 40}, "multiple of 16"),
        ({"class_names": ["none", "a"], "architecture": "resnet"}, "unknown architecture"),
    ],
)
def test_bad_settings_are_refused(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        SegmentationNet(**kwargs)
