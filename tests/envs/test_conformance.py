"""The conformance check covers both observation kinds: it passes a correct lazy env and a correct
plain-dict env, and names what is wrong in envs that break the observe-on-demand contract."""

import numpy as np
import pytest

from imaginenav.core.observations import LazyObservation, camera_key
from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv
from imaginenav.envs.conformance import check_nav_env
from imaginenav.world.config import SensorConfig, SimConfig

pytestmark = pytest.mark.gl


def make(cls, root, rig):
    sensor = SensorConfig(width=48, height=48, rig_headings_deg=SensorConfig.panorama_headings(6) if rig else (0.0,))
    return cls(BuiltinEnvConfig(dataset_root=str(root), split="val", sim=SimConfig(sensor=sensor)))


def entries(env, views, cameras):
    out = {}
    for k, view in zip(cameras, views):
        out[camera_key("rgb", k)] = view.rgb
        out[camera_key("depth", k)] = view.depth[..., None]
        out[camera_key("semantic", k)] = view.semantic[..., None]
        out[camera_key("category", k)] = view.category[..., None]
    return out


class EagerDict(BuiltinNavEnv):
    """Every entry rendered at once, handed out as a plain dict (as Habitat does): correct."""

    def _observe(self):
        return dict(super()._observe())


class ReusesItsBuffers(BuiltinNavEnv):
    """A plain dict whose camera arrays are the env's own buffers, overwritten by the next step."""

    def _observe(self):
        obs = dict(super()._observe())
        buffers = self.__dict__.setdefault("_buffers", {})
        for key, value in obs.items():
            if key in ("gps", "compass", "objectgoal"):
                continue
            buffer = buffers.setdefault(key, np.empty_like(value))
            np.copyto(buffer, value)
            obs[key] = buffer
        return obs


class RendersAtReadTime(BuiltinNavEnv):
    """Lazy, but the pose is looked up when an entry is read, not fixed when the step observed."""

    def _observe(self):
        good = super()._observe()
        eager = {key: good[key] for key in ("gps", "compass", "objectgoal")}
        state = self._state  # the live body: later steps move it
        cameras = range(len(self.camera_spec.rig_headings))

        def late():
            headings = [self.camera_spec.rig_headings[k] for k in cameras]
            return entries(self, self._render_world(state.position, state.yaw, headings, state.pitch), cameras)

        return LazyObservation(eager, [([key for key in good if key not in eager], late)])


class OneGroup(BuiltinNavEnv):
    """Lazy and posed right, but the whole rig is one group: reading camera 0 renders all six."""

    def _observe(self):
        good = super()._observe()
        eager = {key: good[key] for key in ("gps", "compass", "objectgoal")}
        rest = [key for key in good if key not in eager]
        return LazyObservation(eager, [(rest, lambda: {key: good[key] for key in rest})])


@pytest.mark.parametrize("rig", [False, True])
def test_a_plain_dict_env_passes(builtin_dataset, rig):
    env = make(EagerDict, builtin_dataset, rig)
    assert not isinstance(env.reset(), LazyObservation)
    check_nav_env(env)
    env.close()


def test_the_builtin_env_hands_out_lazy_observations_that_pass(builtin_dataset):
    env = make(BuiltinNavEnv, builtin_dataset, rig=True)
    assert isinstance(env.reset(), LazyObservation)
    check_nav_env(env)
    env.close()


@pytest.mark.parametrize(
    "cls, rig, message",
    [
        (ReusesItsBuffers, False, "read after later steps"),
        (RendersAtReadTime, False, "read after later steps"),
        (OneGroup, True, "camera 0 alone also rendered"),
    ],
)
def test_a_broken_observation_is_named(builtin_dataset, cls, rig, message):
    env = make(cls, builtin_dataset, rig)
    with pytest.raises(AssertionError, match=message):
        check_nav_env(env)
    env.close()


def test_a_mid_episode_observation_read_late_is_checked_against_a_replay(builtin_dataset, monkeypatch):
    # The start's check alone would not see an env that goes wrong only after its first step.
    from imaginenav.envs import conformance

    monkeypatch.setattr(conformance, "_check_start_rig", lambda env, first: None)
    env = make(RendersAtReadTime, builtin_dataset, rig=False)
    with pytest.raises(AssertionError, match="read after two later steps vs read at once"):
        check_nav_env(env)
    env.close()
