"""LazyObservation: entries in groups, each rendered once, on first read; listing renders nothing."""

import numpy as np
import pytest

from imaginenav.core.observations import CameraSpec, LazyObservation, forward_view, views_from_observations
from imaginenav.core.types import Intrinsics


class Counting:
    """A group's render function that counts its calls and gives ``keys`` (plus ``extra``)."""

    def __init__(self, keys, extra=()):
        self.keys, self.extra, self.calls = list(keys), list(extra), 0

    def __call__(self):
        self.calls += 1
        return {key: np.full((2, 2, 1), self.calls, np.float32) for key in self.keys + self.extra}


def make(extra=()):
    front, rest = Counting(["rgb", "depth"]), Counting(["rgb_1", "depth_1"], extra)
    eager = {"gps": np.zeros(2, np.float32), "compass": np.zeros(1, np.float32)}
    return LazyObservation(eager, [(front.keys, front), (["rgb_1", "depth_1"], rest)]), front, rest


def test_listing_keys_renders_nothing_and_keeps_the_order():
    obs, front, rest = make()
    assert list(obs) == ["gps", "compass", "rgb", "depth", "rgb_1", "depth_1"]
    assert len(obs) == 6 and "rgb_1" in obs and "semantic" not in obs
    assert set(obs.keys()) == set(obs) and obs.renders == 0
    assert (front.calls, rest.calls) == (0, 0)
    assert obs.is_rendered("gps") and not obs.is_rendered("rgb")


def test_a_group_is_rendered_once_on_first_read_and_alone():
    obs, front, rest = make()
    first = obs["depth"]
    assert (front.calls, rest.calls, obs.renders) == (1, 0, 1)
    assert obs.is_rendered("rgb") and not obs.is_rendered("rgb_1")
    assert obs["depth"] is first and obs["rgb"] is not None and front.calls == 1
    obs["rgb_1"], obs["depth_1"]
    assert (front.calls, rest.calls, obs.renders) == (1, 1, 2)
    # Reading everything again (as dict() does) renders nothing more.
    assert set(dict(obs)) == set(obs) and obs.renders == 2


def test_unknown_key_is_a_key_error_and_get_gives_the_default():
    obs, front, rest = make()
    with pytest.raises(KeyError):
        obs["semantic_3"]
    assert obs.get("semantic_3", "none") == "none" and obs.renders == 0


def test_a_group_that_does_not_give_its_keys_is_an_error():
    bad = LazyObservation({}, [(["rgb", "depth"], lambda: {"rgb": np.zeros(1)})])
    with pytest.raises(KeyError, match="depth"):
        bad["rgb"]


def test_a_key_given_twice_is_refused():
    with pytest.raises(ValueError, match="gps"):
        LazyObservation({"gps": 0}, [(["gps"], dict)])
    with pytest.raises(ValueError, match="rgb"):
        LazyObservation({}, [(["rgb"], dict), (["rgb"], dict)])


def test_views_read_only_the_cameras_asked_for():
    obs, front, rest = make()
    spec = CameraSpec(intrinsics=Intrinsics.from_hfov(2, 2, 90.0), rig_headings=(0.0, 1.0))
    views = forward_view(obs, spec)
    assert len(views) == 1 and (front.calls, rest.calls) == (1, 0)
    assert len(views_from_observations(obs, spec)) == 2 and rest.calls == 1
