"""The warp synthesizer against the oracle (the real render at the pose), with the real Renderer.

Scene: a 6 x 6 m room (floor, ceiling, four walls) with a sofa 3 m in front of the camera against the
back wall 4 m away, and a plant beside it. The source view looks at the sofa from the room's middle;
both synthesizers imagine the view after a forward move of 0.5 m, a sideways move of 0.3 m and a 30°
turn (each way), through an env-like object whose ``render_episode_pose`` renders with the Renderer.

"Visible in both views" is computed with depth, not taken from the warp: an oracle pixel counts when
its 3D point (the oracle's depth, back-projected) projects into the source image, in front of the
source camera, where the source depth agrees with it within 5% (so it is not hidden there), and
neither depth is at the sensor's limits (no geometry). On those pixels the warp must agree with the
oracle on at least 90%: colour within ``COLOUR_TOLERANCE`` on every channel and equal instance ids;
on the objects' pixels alone too. A control checks the measure fails a warp to the wrong pose.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.types import View
from imaginenav.world.config import SensorConfig
from imaginenav.world.furniture import add_plant, add_sofa
from imaginenav.world.house import CATEGORIES
from imaginenav.world.scene import Material, MeshBuilder, SceneMesh

pytestmark = pytest.mark.gl

CAMERA_HEIGHT = 0.88
COLOUR_TOLERANCE = 16
"""Largest per-channel difference (of 255) that counts as the same colour: the renderer's camera-borne
light brightens a surface as the camera nears it (about 12 levels for 0.5 m at 2.5 m)."""
MIN_AGREEMENT = 0.90
SOFA, PLANT = 1, 2

POSES = {
    "forward_0.5m": RelativePose(0.0, 0.5, 0.0),
    "right_0.3m": RelativePose(0.3, 0.0, 0.0),
    "left_0.3m": RelativePose(-0.3, 0.0, 0.0),
    "turn_left_30deg": RelativePose(0.0, 0.0, math.radians(30.0)),
    "turn_right_30deg": RelativePose(0.0, 0.0, -math.radians(30.0)),
}


def room_with_sofa() -> SceneMesh:
    b = MeshBuilder()
    rng = np.random.default_rng(1)
    wall = CATEGORIES["wall"]
    b.add_box((0.0, -0.025, -1.0), (6.0, 0.05, 6.0), (0.60, 0.45, 0.30), Material.WOOD, 0, CATEGORIES["floor"])
    b.add_box((0.0, 2.625, -1.0), (6.0, 0.05, 6.0), (0.95, 0.95, 0.94), Material.PAINT, 0, CATEGORIES["ceiling"])
    b.add_box((0.0, 1.3, -4.05), (6.0, 2.6, 0.1), (0.85, 0.82, 0.74), Material.PAINT, 0, wall)
    b.add_box((0.0, 1.3, 2.05), (6.0, 2.6, 0.1), (0.85, 0.82, 0.74), Material.PAINT, 0, wall)
    b.add_box((-3.05, 1.3, -1.0), (0.1, 2.6, 6.2), (0.60, 0.68, 0.72), Material.PAINT, 0, wall)
    b.add_box((3.05, 1.3, -1.0), (0.1, 2.6, 6.2), (0.60, 0.68, 0.72), Material.PAINT, 0, wall)
    add_sofa(b, (0.0, -3.0), 0.0, SOFA, CATEGORIES["sofa"], rng, width=1.9, depth=0.9, height=0.85)
    add_plant(b, (1.6, -3.5), 0.0, PLANT, CATEGORIES["plant"], rng, width=0.45, depth=0.45, height=1.1)
    return b.build()


class RendererEnv:
    """The slice of a NavEnv the oracle needs; the episode frame is the world frame here."""

    def __init__(self, renderer, camera_height: float) -> None:
        from imaginenav.core.observations import CameraSpec

        self.renderer = renderer
        self.camera_spec = CameraSpec(intrinsics=renderer.intrinsics, camera_height=camera_height)

    def render_episode_pose(self, position, yaw, heading_offsets=(0.0,), pitch=0.0) -> list[View]:
        poses = [camera_to_world(position, yaw + off, pitch, self.camera_spec.camera_height) for off in heading_offsets]
        return self.renderer.render(poses, heading_offsets=list(heading_offsets))


@pytest.fixture(scope="module")
def setup():
    from imaginenav.world.render import Renderer

    # Not square, so that a mix-up of width and height (or of fx and fy) shows.
    sensor = SensorConfig(width=160, height=120, camera_height=CAMERA_HEIGHT)
    renderer = Renderer(room_with_sofa(), sensor)
    env = RendererEnv(renderer, CAMERA_HEIGHT)
    source = env.render_episode_pose([0.0, 0.0, 0.0], 0.0)[0]
    yield env, source
    renderer.close()


def visible_in_both(source: View, target: View) -> np.ndarray:
    """(H, W) bool: target pixels whose 3D point is seen, unoccluded, by the source camera."""
    k = target.intrinsics
    h, w = target.depth.shape
    lo, hi = target.depth_range
    rows, cols = np.mgrid[0:h, 0:w]
    z = target.depth.astype(np.float64)
    x = (cols + 0.5 - k.cx) / k.fx * z
    y = -(rows + 0.5 - k.cy) / k.fy * z
    world = np.stack([x, y, -z, np.ones_like(z)], -1) @ np.asarray(target.camera_to_world).T
    in_source = world @ np.linalg.inv(np.asarray(source.camera_to_world)).T
    zs = -in_source[..., 2]
    safe = np.maximum(zs, 1e-9)
    u = np.floor(in_source[..., 0] / safe * k.fx + k.cx).astype(np.int64)
    v = np.floor(-in_source[..., 1] / safe * k.fy + k.cy).astype(np.int64)
    inside = (zs > 0.05) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    source_depth = np.full(z.shape, np.nan)
    source_depth[inside] = source.depth[v[inside], u[inside]]
    with np.errstate(invalid="ignore"):
        unoccluded = np.abs(source_depth - zs) <= 0.05 * zs
        geometry = (z > lo + 1e-3) & (z < hi - 1e-3) & (source_depth > lo + 1e-3) & (source_depth < hi - 1e-3)
    return inside & unoccluded & geometry


def agreement(warped: View, oracle: View, mask: np.ndarray) -> float:
    colour = np.abs(warped.rgb.astype(np.int32) - oracle.rgb.astype(np.int32)).max(axis=-1) <= COLOUR_TOLERANCE
    ids = warped.semantic == oracle.semantic
    return float((colour & ids)[mask].mean())


@pytest.mark.parametrize("name", list(POSES))
def test_warp_agrees_with_the_oracle_where_both_see(setup, name):
    from imaginenav.synthesizers.oracle import OracleSynthesizer
    from imaginenav.synthesizers.warp import WarpSynthesizer

    env, source = setup
    pose = POSES[name]
    assert (source.semantic == SOFA).sum() > 1000, "the source view must face the sofa"
    oracle = OracleSynthesizer(env).imagine(source, pose)
    warped = WarpSynthesizer().imagine(source, pose)
    assert warped.rgb.shape == oracle.rgb.shape == (120, 160, 3)
    np.testing.assert_allclose(warped.camera_to_world, oracle.camera_to_world, atol=1e-9)

    both = visible_in_both(source, oracle)
    # A turn of 30° keeps about 60% of a 79° view; a move keeps nearly all of it.
    assert both.mean() > (0.5 if pose.theta else 0.85), f"only {both.mean():.0%} of the view is seen from both poses"
    objects = both & (oracle.semantic > 0)
    assert objects.sum() > 800, "the imagined view must still show the sofa"
    overall = agreement(warped, oracle, both)
    on_objects = agreement(warped, oracle, objects)
    assert overall >= MIN_AGREEMENT, f"{name}: warp agrees with the oracle on {overall:.1%} of pixels seen from both"
    assert on_objects >= MIN_AGREEMENT, f"{name}: warp agrees with the oracle on {on_objects:.1%} of the objects' pixels"
    # The warp's own record of where its points landed covers what both cameras see.
    assert warped.meta["warped_mask"][both].mean() > 0.98


@pytest.mark.parametrize(
    "true_pose, wrong_pose",
    [
        (POSES["right_0.3m"], POSES["left_0.3m"]),
        (POSES["turn_left_30deg"], POSES["turn_right_30deg"]),
        (POSES["forward_0.5m"], RelativePose(0.0, 0.0, 0.0)),
    ],
)
def test_the_measure_rejects_a_warp_to_the_wrong_pose(setup, true_pose, wrong_pose):
    """Control: the object-pixel agreement would catch a sign error or a move left out."""
    from imaginenav.synthesizers.oracle import OracleSynthesizer
    from imaginenav.synthesizers.warp import WarpSynthesizer

    env, source = setup
    oracle = OracleSynthesizer(env).imagine(source, true_pose)
    warped = WarpSynthesizer().imagine(source, wrong_pose)
    objects = visible_in_both(source, oracle) & (oracle.semantic > 0)
    assert agreement(warped, oracle, objects) < 0.75
