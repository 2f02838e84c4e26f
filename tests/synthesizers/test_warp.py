"""The depth-warp synthesizer against analytically ray-cast ground truth (a room with a box)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imaginenav.core.geometry import RelativePose, apply_relative_pose, camera_to_world
from imaginenav.core.protocols import EnvBound, ViewSynthesizer
from imaginenav.core.types import Intrinsics, View
from imaginenav.synthesizers.warp import WarpConfig, WarpInputError, WarpSynthesizer, target_camera_pose

CAMERA_HEIGHT = 0.88
DEPTH_RANGE = (0.5, 5.0)
INTRINSICS = Intrinsics.from_hfov(256, 256, 79.0)
BOX_MIN = np.array([-0.45, 0.0, -2.4])
BOX_MAX = np.array([0.30, 0.9, -1.8])
BOX_INSTANCE, BOX_CATEGORY = 7, 5
ROOM = {"x": (-2.5, 2.5), "z": (-4.5, 1.5), "ceiling": 2.6}


def _shade(points: np.ndarray, surface: np.ndarray) -> np.ndarray:
    """A smooth texture per surface (0 floor, 1 wall, 2 ceiling, 3 box), from the world point."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    two_pi = 2.0 * math.pi
    rgb = np.zeros((points.shape[0], 3))
    floor, wall, ceiling, box = (surface == k for k in range(4))
    flat = 0 * x
    rgb[floor] = np.stack([128 + 90 * np.sin(two_pi * x / 0.9), 128 + 90 * np.sin(two_pi * z / 0.9), 60 + flat], 1)[floor]
    rgb[wall] = np.stack([128 + 90 * np.sin(two_pi * (x + z) / 1.1), 100 + flat, 128 + 90 * np.cos(two_pi * y / 0.8)], 1)[wall]
    rgb[ceiling] = 220
    rgb[box] = np.stack([220 + flat, 60 + 150 * y / 0.9, 90 + 60 * np.sin(two_pi * (x + z) / 0.6)], 1)[box]
    return np.clip(rgb, 0, 255)


def raycast(pose: np.ndarray, intr: Intrinsics = INTRINSICS):
    """Ground truth of a camera: true z-depth, world points, rgb, instance and category ids."""
    u = (np.arange(intr.width) + 0.5 - intr.cx) / intr.fx
    v = (np.arange(intr.height) + 0.5 - intr.cy) / intr.fy
    uu, vv = np.meshgrid(u, v)
    # Unnormalised ray with camera z = -1: the ray parameter t is the z-depth itself.
    dirs_cam = np.stack([uu, -vv, -np.ones_like(uu)], -1).reshape(-1, 3)
    dirs = dirs_cam @ pose[:3, :3].T
    origin = pose[:3, 3]
    n = dirs.shape[0]
    best_t = np.full(n, np.inf)
    surface = np.full(n, -1)

    def plane(axis: int, value: float, kind: int) -> None:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (value - origin[axis]) / dirs[:, axis]
        ok = (t > 1e-6) & (t < best_t)
        best_t[ok] = t[ok]
        surface[ok] = kind

    plane(1, 0.0, 0)
    plane(1, ROOM["ceiling"], 2)
    for axis, key in ((0, "x"), (2, "z")):
        for value in ROOM[key]:
            plane(axis, value, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (BOX_MIN - origin) / dirs
        t2 = (BOX_MAX - origin) / dirs
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    box_hit = (t_near <= t_far) & (t_near > 1e-6) & (t_near < best_t)
    best_t[box_hit] = t_near[box_hit]
    surface[box_hit] = 3

    points = origin + dirs * best_t[:, None]
    rgb = _shade(points, surface).astype(np.uint8)
    category = np.choose(surface, [1, 2, 3, BOX_CATEGORY]).astype(np.int32)
    instance = np.where(surface == 3, BOX_INSTANCE, 0).astype(np.int32)
    shape = (intr.height, intr.width)
    return (
        best_t.reshape(shape),
        points.reshape(shape + (3,)),
        rgb.reshape(shape + (3,)),
        instance.reshape(shape),
        category.reshape(shape),
    )


def make_view(pose: np.ndarray, heading_offset: float = 0.0) -> View:
    depth, _, rgb, instance, category = raycast(pose)
    return View(
        rgb=rgb,
        depth=np.clip(depth, *DEPTH_RANGE).astype(np.float32),
        intrinsics=INTRINSICS,
        camera_to_world=pose,
        semantic=instance,
        category=category,
        depth_range=DEPTH_RANGE,
        heading_offset=heading_offset,
    )


def visible_in_both(source_pose: np.ndarray, target_pose: np.ndarray) -> np.ndarray:
    """Target pixels whose surface point is within range in the target and seen (in range) by the source."""
    true_target_depth, points, *_ = raycast(target_pose)
    source_depth, *_ = raycast(source_pose)
    world_to_source = np.linalg.inv(source_pose)
    p = points.reshape(-1, 3) @ world_to_source[:3, :3].T + world_to_source[:3, 3]
    z = -p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = INTRINSICS.fx * p[:, 0] / z + INTRINSICS.cx
        v = INTRINSICS.cy - INTRINSICS.fy * p[:, 1] / z
    inside = (z > 0) & (u >= 0) & (u < INTRINSICS.width) & (v >= 0) & (v < INTRINSICS.height)
    iu = np.clip(np.nan_to_num(u).astype(int), 0, INTRINSICS.width - 1)
    iv = np.clip(np.nan_to_num(v).astype(int), 0, INTRINSICS.height - 1)
    seen_depth = source_depth[iv, iu]
    unoccluded = np.abs(seen_depth - z) < 0.02 * z + 0.02
    in_range = (true_target_depth.ravel() < DEPTH_RANGE[1]) & (z < DEPTH_RANGE[1]) & (z > DEPTH_RANGE[0])
    return (inside & unoccluded & in_range).reshape(INTRINSICS.height, INTRINSICS.width)


SOURCE_POSITION = np.array([0.3, 0.0, 0.4])
SOURCE_YAW = math.radians(12.0)


@pytest.mark.parametrize(
    "pose, pitch",
    [
        (RelativePose(0.0, 0.5, 0.0), 0.0),
        (RelativePose(0.3, 0.0, 0.0), 0.0),
        (RelativePose(0.0, 0.0, math.radians(30.0)), 0.0),
        (RelativePose(-0.2, 0.4, math.radians(-30.0)), math.radians(-15.0)),
    ],
    ids=["forward_0.5m", "right_0.3m", "turn_left_30deg", "mixed_pitched"],
)
def test_warp_matches_ground_truth(pose: RelativePose, pitch: float) -> None:
    source_pose = camera_to_world(SOURCE_POSITION, SOURCE_YAW, pitch, CAMERA_HEIGHT)
    source = make_view(source_pose, heading_offset=math.radians(60.0))
    # Ground truth target pose from core/geometry's conventions (not the synthesizer's helper).
    position, yaw = apply_relative_pose(SOURCE_POSITION, SOURCE_YAW, pose)
    truth_pose = camera_to_world(position, yaw, pitch, CAMERA_HEIGHT)

    imagined = WarpSynthesizer().imagine(source, pose)

    assert np.allclose(imagined.camera_to_world, truth_pose, atol=1e-9)
    assert imagined.rgb.shape == source.rgb.shape and imagined.rgb.dtype == np.uint8
    assert imagined.intrinsics == source.intrinsics
    assert imagined.heading_offset == pytest.approx(math.radians(60.0) + pose.theta)
    truth_depth, _, truth_rgb, truth_instance, truth_category = raycast(truth_pose)
    both = visible_in_both(source_pose, truth_pose)
    assert both.mean() > 0.4  # the comparison covers much of the image

    colour_ok = np.abs(imagined.rgb.astype(int) - truth_rgb.astype(int)).max(axis=2) <= 40
    ids_ok = (imagined.semantic == truth_instance) & (imagined.category == truth_category)
    depth_ok = np.abs(imagined.depth - np.clip(truth_depth, *DEPTH_RANGE)) <= 0.03 * truth_depth + 0.02
    agree = colour_ok & ids_ok & depth_ok
    assert agree[both].mean() >= 0.90, f"only {agree[both].mean():.3f} of co-visible pixels agree"
    # The box is where it should be: its pixels overlap the truth's.
    box_truth = (truth_instance == BOX_INSTANCE) & both
    assert ((imagined.semantic == BOX_INSTANCE) & box_truth).sum() >= 0.9 * box_truth.sum()
    assert 0.0 <= imagined.meta["hole_fraction"] < 0.5
    assert imagined.meta["pose"] == pose.to_dict()


def test_identity_pose_reproduces_source() -> None:
    source = make_view(camera_to_world(SOURCE_POSITION, SOURCE_YAW, 0.0, CAMERA_HEIGHT))
    imagined = WarpSynthesizer().imagine(source, RelativePose(0.0, 0.0, 0.0))
    assert np.array_equal(imagined.rgb, source.rgb)
    assert np.array_equal(imagined.category, source.category)
    assert np.allclose(imagined.depth, source.depth, atol=1e-4)
    assert imagined.meta["hole_fraction"] == 0.0


def test_turn_reveals_unfilled_strip_with_neutral_colour_and_no_ids() -> None:
    source = make_view(camera_to_world(SOURCE_POSITION, SOURCE_YAW, 0.0, CAMERA_HEIGHT))
    imagined = WarpSynthesizer(WarpConfig(max_fill_px=4)).imagine(source, RelativePose(0.0, 0.0, math.radians(60.0)))
    # A 60 degree left turn with a 79 degree field of view leaves the left ~40% unseen.
    assert imagined.meta["hole_fraction"] > 0.3
    left_strip = imagined.rgb[:, :40]
    assert (left_strip == 128).all()
    assert (imagined.category[:, :40] == 0).all()


def test_far_pixels_kept_or_dropped() -> None:
    pose = camera_to_world(SOURCE_POSITION, SOURCE_YAW, 0.0, CAMERA_HEIGHT)
    source = make_view(pose)
    source.depth[:20, :] = DEPTH_RANGE[1]  # top rows: "too far"
    kept = WarpSynthesizer().imagine(source, RelativePose(0.0, 0.0, 0.0))
    dropping = WarpSynthesizer(WarpConfig(keep_far_pixels=False, max_fill_px=0.5))
    dropped = dropping.imagine(source, RelativePose(0.0, 0.0, 0.0))
    assert np.all(kept.depth[:20] == DEPTH_RANGE[1])
    assert kept.meta["hole_fraction"] == 0.0
    far_fraction = float((source.depth >= DEPTH_RANGE[1]).mean())
    assert far_fraction >= 20 / 256
    assert dropped.meta["hole_fraction"] == pytest.approx(far_fraction, abs=1e-6)


def test_batch_and_missing_channels_and_bad_input() -> None:
    pose = camera_to_world(SOURCE_POSITION, SOURCE_YAW, 0.0, CAMERA_HEIGHT)
    source = make_view(pose).with_(semantic=None, category=None)
    synth = WarpSynthesizer()
    out = synth.imagine_batch([source, source], [RelativePose(0, 0.5, 0), RelativePose(0.2, 0, 0)])
    assert len(out) == 2 and out[0].semantic is None and out[0].category is None
    assert np.allclose(out[1].camera_to_world, target_camera_pose(pose, RelativePose(0.2, 0, 0)))
    with pytest.raises(WarpInputError, match="poses"):
        synth.imagine_batch([source], [])
    with pytest.raises(WarpInputError, match="depth shape"):
        synth.imagine(source.with_(depth=source.depth[:10]), RelativePose(0, 0.5, 0))


class _RayCastEnv:
    """A stand-in env: renders the analytic room at an episode-frame pose, as NavEnv.render_episode_pose."""

    def __init__(self, camera_height: float = CAMERA_HEIGHT) -> None:
        from imaginenav.core.observations import CameraSpec

        self.calls: list[tuple] = []
        self.camera_spec = CameraSpec(intrinsics=INTRINSICS, camera_height=camera_height)

    def render_episode_pose(self, position, yaw, heading_offsets=(0.0,), pitch=0.0):
        self.calls.append((np.asarray(position, dtype=float), yaw, tuple(heading_offsets), pitch))
        return [make_view(camera_to_world(position, yaw + off, pitch, CAMERA_HEIGHT), off) for off in heading_offsets]


def test_oracle_renders_true_view_and_agrees_with_warp() -> None:
    from imaginenav.synthesizers.oracle import OracleNotBoundError, OracleSynthesizer

    pose = RelativePose(0.2, 0.5, math.radians(-30.0))
    pitch = math.radians(-10.0)
    source_pose = camera_to_world(SOURCE_POSITION, SOURCE_YAW, pitch, CAMERA_HEIGHT)
    source = make_view(source_pose, heading_offset=math.radians(120.0))
    oracle = OracleSynthesizer()
    assert isinstance(oracle, EnvBound) and isinstance(oracle, ViewSynthesizer) and oracle.has_semantics
    with pytest.raises(OracleNotBoundError, match="bind"):
        oracle.imagine(source, pose)
    with pytest.raises(TypeError, match="render_episode_pose"):
        oracle.bind(object())
    env = _RayCastEnv()
    oracle.bind(env)
    # The camera height comes from the bound renderer's camera spec unless it is given.
    assert oracle.camera_height == CAMERA_HEIGHT
    assert OracleSynthesizer(_RayCastEnv(camera_height=1.25)).camera_height == 1.25
    assert OracleSynthesizer(_RayCastEnv(camera_height=1.25), camera_height=0.5).camera_height == 0.5
    truth = oracle.imagine(source, pose)
    # The default imagine_batch (the Protocol's) imagines each pair in turn, and checks the lengths.
    (again,) = oracle.imagine_batch([source], [pose])
    assert np.array_equal(again.rgb, truth.rgb)
    with pytest.raises(ValueError, match="1 views but 0 poses"):
        oracle.imagine_batch([source], [])
    env.calls.clear()
    truth = oracle.imagine(source, pose)

    position, yaw = apply_relative_pose(SOURCE_POSITION, SOURCE_YAW, pose)
    called_position, called_yaw, offsets, called_pitch = env.calls[0]
    assert np.allclose(called_position, position) and called_position[1] == pytest.approx(0.0)
    assert called_yaw == pytest.approx(yaw) and offsets == (0.0,) and called_pitch == pytest.approx(pitch)
    assert np.allclose(truth.camera_to_world, camera_to_world(position, yaw, pitch, CAMERA_HEIGHT))
    assert truth.heading_offset == pytest.approx(math.radians(120.0) + pose.theta)
    assert truth.meta["synthesizer"] == "oracle" and truth.meta["pose"] == pose.to_dict()

    warped = WarpSynthesizer().imagine(source, pose)
    assert np.allclose(warped.camera_to_world, truth.camera_to_world)
    both = visible_in_both(source_pose, truth.camera_to_world) & warped.meta["warped_mask"]
    assert both.mean() > 0.4
    assert (warped.category == truth.category)[both].mean() > 0.95


def test_batch_warps_each_view_as_alone_without_leaking_between_views() -> None:
    """One pass over several views (two intrinsics groups, one view no point reaches) gives what each
    view warped by itself gives: the z-buffer and the hole fill stay inside a view's block."""
    poses = [
        RelativePose(0.0, 0.5, 0.0),
        RelativePose(0.3, 0.2, math.radians(25.0)),
        RelativePose(0.0, 0.0, math.pi),  # turned around: no source point lands in view
        RelativePose(-0.2, 0.4, math.radians(-30.0)),
    ]
    views = [make_view(camera_to_world(SOURCE_POSITION, SOURCE_YAW + k * 0.7, 0.0, CAMERA_HEIGHT)) for k in range(4)]
    small = Intrinsics.from_hfov(128, 128, 79.0)
    views[3] = views[3].with_(
        rgb=views[3].rgb[::2, ::2].copy(),
        depth=views[3].depth[::2, ::2].copy(),
        semantic=views[3].semantic[::2, ::2].copy(),
        category=views[3].category[::2, ::2].copy(),
        intrinsics=small,
    )
    synth = WarpSynthesizer()
    batched = synth.imagine_batch(views, poses)
    alone = [WarpSynthesizer().imagine(view, pose) for view, pose in zip(views, poses)]
    assert batched[2].meta["hole_fraction"] == 1.0 and batched[2].meta["unfilled_fraction"] == 1.0
    assert (batched[2].rgb == 128).all() and (batched[2].category == 0).all()
    assert batched[3].rgb.shape == (128, 128, 3)
    for got, want in zip(batched, alone):
        for name in ("rgb", "depth", "semantic", "category"):
            assert np.array_equal(getattr(got, name), getattr(want, name)), name
        assert np.array_equal(got.meta["warped_mask"], want.meta["warped_mask"])
        assert got.meta["hole_fraction"] == want.meta["hole_fraction"]
        assert got.meta["unfilled_fraction"] == want.meta["unfilled_fraction"]
        assert np.allclose(got.camera_to_world, want.camera_to_world)
    assert 0.0 < batched[1].meta["hole_fraction"] < 1.0  # a turn and a step: some holes, filled


# -- the compiled kernels against a straightforward numpy reference ------------------------------


def numpy_reference_warp(view: View, pose: RelativePose, cfg: WarpConfig) -> dict[str, np.ndarray]:
    """One view warped by plain numpy passes (the formulation the kernels replaced): projection,
    2x2 splat, two ``np.minimum.at`` z-buffer passes, gathers, scipy's chessboard hole fill."""
    from scipy import ndimage

    intr = view.intrinsics
    h, w = intr.height, intr.width
    n = h * w
    min_depth, max_depth = view.depth_range
    f32 = np.float32
    depth = np.asarray(view.depth, dtype=f32).reshape(n)
    far = depth >= f32(max_depth - cfg.far_tolerance)
    valid = np.isfinite(depth) & (depth > 0)
    if not cfg.keep_far_pixels:
        valid &= ~far
    z = np.where(valid, np.minimum(depth, f32(max_depth)), f32(1.0))
    ray_u = (np.arange(w, dtype=f32) + 0.5 - intr.cx) / intr.fx
    ray_v = (np.arange(h, dtype=f32) + 0.5 - intr.cy) / intr.fy
    xs = np.broadcast_to(ray_u[None, :], (h, w)).ravel() * z
    ys = np.broadcast_to(-ray_v[:, None], (h, w)).ravel() * z
    target = target_camera_pose(view.camera_to_world, pose)
    r = (np.linalg.inv(target) @ np.asarray(view.camera_to_world, dtype=float)).astype(f32)
    xt = r[0, 0] * xs + r[0, 1] * ys - r[0, 2] * z + r[0, 3]
    yt = r[1, 0] * xs + r[1, 1] * ys - r[1, 2] * z + r[1, 3]
    zt = r[2, 2] * z - r[2, 0] * xs - r[2, 1] * ys - r[2, 3]
    valid &= zt > 0.05
    inv_z = f32(1.0) / np.where(valid, zt, f32(1.0))
    u = (f32(intr.fx) * xt) * inv_z + f32(intr.cx - 0.5)
    v = f32(intr.cy - 0.5) - (f32(intr.fy) * yt) * inv_z
    points = np.flatnonzero(valid & (u >= -1.0) & (u < w) & (v >= -1.0) & (v < h))
    u, v = u[points], v[points]
    radius = f32(cfg.splat_radius)
    base_u, base_v = np.floor(u), np.floor(v)
    frac_u, frac_v = u - base_u, v - base_v
    bu, bv = base_u.astype(np.intp), base_v.astype(np.intp)
    u_ok = ((bu >= 0) & (frac_u <= radius), (bu + 1 < w) & (frac_u >= 1 - radius))
    v_ok = ((bv >= 0) & (frac_v <= radius), (bv + 1 < h) & (frac_v >= 1 - radius))
    off_u = (frac_u * frac_u, (1 - frac_u) ** 2)
    off_v = (frac_v * frac_v, (1 - frac_v) ** 2)
    slots = ((0, 0), (1, 0), (0, 1), (1, 1))
    lin = np.stack([np.where(u_ok[du] & v_ok[dv], (bv + dv) * w + bu + du, n) for du, dv in slots])
    dist2 = np.stack([off_u[du] + off_v[dv] for du, dv in slots])
    zz = np.broadcast_to(zt[points], lin.shape)
    nearest = np.full(n + 1, np.inf, dtype=f32)
    np.minimum.at(nearest, lin, zz)
    lin = np.where(zz > nearest[lin] * f32(1.0 + cfg.surface_tolerance), n, lin)
    dist_q = np.minimum(dist2 * f32(255.0 / 1.125), f32(255.0)).astype(np.uint64)
    zbuffer = np.full(n + 1, np.iinfo(np.uint64).max, dtype=np.uint64)
    np.minimum.at(zbuffer, lin, (dist_q << np.uint64(32)) | points.astype(np.uint64))
    hit = zbuffer[:n] != np.iinfo(np.uint64).max
    winner = np.where(hit, zbuffer[:n] & np.uint64(0xFFFFFFFF), n).astype(np.intp)
    channels = {
        "depth": np.append(np.where(far, f32(max_depth), zt), f32(max_depth)),
        "rgb": np.concatenate([np.asarray(view.rgb, dtype=np.uint8).reshape(n, 3), [cfg.hole_color]]).astype(np.uint8),
    }
    for name in ("semantic", "category"):
        if getattr(view, name) is not None:
            channels[name] = np.append(np.asarray(getattr(view, name)).reshape(n), 0).astype(np.int32)
    out = {name: channel[winner] for name, channel in channels.items()}
    if hit.any() and not hit.all():
        distance, (near_v, near_u) = ndimage.distance_transform_cdt(~hit.reshape(h, w), "chessboard", return_indices=True)
        source = (near_v * w + near_u).reshape(n)
        far_hole = distance.reshape(n) > cfg.max_fill_px
        for name, channel in out.items():
            filled = channel[source]
            out[name] = (
                filled if name == "depth" else np.where(far_hole if channel.ndim == 1 else far_hole[:, None], channel, filled)
            )
    out["depth"] = np.clip(out["depth"], min_depth, max_depth)
    out = {name: channel.reshape((h, w, 3) if name == "rgb" else (h, w)) for name, channel in out.items()}
    out["warped_mask"] = hit.reshape(h, w)
    return out


@pytest.mark.parametrize(
    "cfg", [WarpConfig(), WarpConfig(keep_far_pixels=False, splat_radius=1.0, max_fill_px=3.0, surface_tolerance=0.2)]
)
def test_compiled_warp_is_bit_identical_to_numpy_reference(cfg: WarpConfig) -> None:
    """Random source cameras and poses, one batch over views of two sizes and with far pixels: every
    output channel equals the numpy reference bit for bit (float32 arithmetic in the same order)."""
    rng = np.random.default_rng(3)
    views, poses = [], []
    for k in range(4):
        pose = camera_to_world(
            [rng.uniform(-1.0, 1.0), 0.0, rng.uniform(-0.5, 0.5)],
            rng.uniform(-math.pi, math.pi),
            rng.uniform(-0.3, 0.1),
            CAMERA_HEIGHT,
        )
        view = make_view(pose)
        view.depth[:6] = DEPTH_RANGE[1]  # far pixels (kept at max range, or dropped)
        if k == 3:
            view = view.with_(category=None)
        views.append(view)
        poses.append(RelativePose(float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-0.3, 1.5)), float(rng.uniform(-0.7, 0.7))))
    small = Intrinsics.from_hfov(128, 128, 79.0)
    views[2] = views[2].with_(
        rgb=views[2].rgb[::2, ::2].copy(),
        depth=views[2].depth[::2, ::2].copy(),
        semantic=views[2].semantic[::2, ::2].copy(),
        category=views[2].category[::2, ::2].copy(),
        intrinsics=small,
    )
    got = WarpSynthesizer(cfg).imagine_batch(views, poses)
    for k, (view, pose, image) in enumerate(zip(views, poses, got)):
        want = numpy_reference_warp(view, pose, cfg)
        assert 0.0 < image.meta["hole_fraction"] < 1.0, k  # the hole fill is exercised
        assert np.array_equal(image.meta["warped_mask"], want["warped_mask"]), k
        for name in ("rgb", "depth", "semantic", "category"):
            channel = getattr(image, name)
            if name not in want:
                assert channel is None
                continue
            assert channel.dtype == want[name].dtype and np.array_equal(channel, want[name]), (k, name)


def test_chessboard_nearest_matches_scipy_including_ties() -> None:
    """The hole-fill kernel picks the same nearest pixel as ``distance_transform_cdt`` (ties included)
    on sparse random masks, per view of a stack; a view with no hit keeps distance -1."""
    from scipy import ndimage

    from imaginenav.synthesizers.warp_kernels import chessboard_nearest

    rng = np.random.default_rng(5)
    hit = rng.random((3, 37, 53)) < np.array([0.02, 0.3, 0.0])[:, None, None]
    distance, nearest = chessboard_nearest(hit)
    for k in range(2):
        want_distance, (near_v, near_u) = ndimage.distance_transform_cdt(~hit[k], "chessboard", return_indices=True)
        assert np.array_equal(distance[k], want_distance)
        assert np.array_equal(nearest[k] - k * 37 * 53, near_v * 53 + near_u)
    assert (distance[2] == -1).all()


def test_carry_labels_false_warps_rgbd_only_with_the_same_pixels() -> None:
    source = make_view(camera_to_world(SOURCE_POSITION, SOURCE_YAW, 0.0, CAMERA_HEIGHT))
    assert source.category is not None
    pose = RelativePose(0.2, 0.6, math.radians(10.0))
    with_labels = WarpSynthesizer().imagine(source, pose)
    rgbd_only = WarpSynthesizer(WarpConfig(carry_labels=False))
    assert rgbd_only.has_semantics is False and WarpSynthesizer().has_semantics is True
    imagined = rgbd_only.imagine(source, pose)
    assert imagined.category is None and imagined.semantic is None
    assert np.array_equal(imagined.rgb, with_labels.rgb) and np.array_equal(imagined.depth, with_labels.depth)
