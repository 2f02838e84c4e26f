"""Server-side adapter for YorkU CVIL's diffusion novel-view models, and the camera conversions.

Models (each needs a CUDA GPU, its own conda env and its own checkout; nothing here imports them):

* **Photoconsistent-NVS** — "Long-Term Photometric Consistent Novel View Synthesis with Diffusion
  Models", Yu et al., ICCV 2023 (https://github.com/YorkUCVIL/Photoconsistent-NVS). The model the
  ImagineNav paper uses.
* **PolyOculus** — "PolyOculus: Simultaneous Multi-view Image-based Novel View Synthesis", Yu et al.
  (https://github.com/YorkUCVIL/PolyOculus-NVS).

Neither repository offers a Python API: both are driven by a *sampling spec* directory and a
script, as their READMEs document. This adapter writes that directory inside the user's checkout
and runs the documented script with the checkout's own interpreter (``python`` of its conda env):

* Photoconsistent-NVS: ``<checkout>/instance-data/<run>/init-ims/NNNN.png``, an empty ``samples/``
  and ``sampling-spec.json`` = ``{"focal_y", "poses": [4x4 ...], "dependencies", "generation_order"}``;
  then ``cd <checkout>/src && python scripts/sample-trajectory.py -o <run> -s STEPS -e EPOCH``; the
  images come back as ``<run>/samples/00000000/images/NNNN.png``. Weights (README): the VQGAN at
  ``instance-data/taming-32-4-realestate-256.ckpt``, the diffusion model at
  ``instance-data/checkpoints/2000-00000000.pth``.
* PolyOculus: ``<instance_data_dir>/<run>/scenes/0000/observed/images/NNNN.png`` and a
  ``sampling-spec.json`` = ``{"focal_y", "poses", "generation_sets", "generation_sets_conditioning"}``;
  then ``python scripts/encode-latent.py -c CONFIG -o <run>`` and
  ``python scripts/sample-from-spec.py -c CONFIG -o <run> -s 0``; the images come back as
  ``scenes/0000/samples/0000/images/NNNN.png``. ``instance_data_dir`` is read from the config yaml
  (``'../instance_data-realestate-multiview_ldm'`` for ``realestate-multiview_ldm.yaml``).

ASSUMPTIONS (read from the repositories' scripts, not run here: no GPU, no weights on this
machine): the spec keys and output paths above; each pair "source at index 2k, target at 2k+1"
is generated conditioned on its own source only, so a whole batch of (view, pose) pairs is one
script run (one model load); poses are 4x4 camera-to-world matrices of a Blender/OpenGL camera
(looks down -z, +y up, +x right) and only their relative transforms matter; ``focal_y`` is the
focal length divided by the (square) image side; images are 256x256.

Camera conversions (pure, tested): ``relative_camera_matrix`` (our ``RelativePose`` -> 4x4 pose of
the target camera in the source camera's frame, its translation times ``pose_scale``),
``normalized_focal``, and the framing of a non-square frame in the models' square:

* ``framing="letterbox"`` (the default): the whole frame padded to a square with black bars
  (``letterbox_box`` / ``letterbox_resize``), so the model sees the camera's full field of view (a
  640x480 habitat frame keeps all of it; a centre crop would drop a quarter), and the generated
  square cropped back to the frame (``unletterbox``): the imagined view covers the whole frame.
* ``framing="crop"``: the largest centred square (``center_crop_box`` / ``center_crop_resize``), put
  back with black margins (``paste_center``); ``meta["valid_box"]`` marks the generated part.

An imagined ``View`` keeps the source's intrinsics and resolution. It has **no depth** (diffusion
gives no geometry): its ``depth`` is all NaN, "no reading" at every pixel, and ``meta["has_depth"]``
is False; depth readers skip non-finite values (``planners.vlm.free_space_ahead``,
``planners.semantic``), where zeros would read as "an obstacle at 0 m" to any that does not.

**Pose scale.** Photoconsistent-NVS was trained on RealEstate10K, whose camera poses come from
structure-from-motion: each clip's scale is arbitrary, not metres. ``pose_scale`` (model units per
metre) multiplies our metric translations; 1.0 assumes metres, which nothing guarantees. Calibrate it
once per model and camera (:func:`calibrate_pose_scale`):

1. render pairs at known distances with a real renderer (any env's ``PoseRenderer``; in habitat,
   ``HabitatNavEnv.render_pose``): a source view and the true view ``d`` metres ahead, for ``d`` in,
   say, 0.5, 1, 2 and 3 m, at a few dozen places (:func:`calibration_pairs`);
2. imagine each target from its source at every candidate scale (e.g. 0.25 to 4, log-spaced);
3. score each scale by the mean photometric agreement (PSNR of grey levels) between imagined and
   true targets, and keep the best (:func:`calibrate_pose_scale` returns the whole curve: a flat
   one says the model barely moves the camera, and no scale will help).

Then pass it: ``--kwargs '{"checkout": ..., "pose_scale": S}'`` to the server. The rotation needs
no scale (angles are angles).
"""

from __future__ import annotations

import json
import logging
import math
import re
import shutil
import subprocess
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from imaginenav.core.errors import InputError
from imaginenav.core.geometry import RelativePose, apply_relative_pose, camera_to_world
from imaginenav.core.protocols import ViewSynthesizer
from imaginenav.core.types import Intrinsics, View

logger = logging.getLogger(__name__)

__all__ = [
    "CVILConfig",
    "CVILDiffusionSynthesizer",
    "CVILCheckoutError",
    "CVILSamplingError",
    "relative_camera_matrix",
    "camera_pitch",
    "target_camera_to_world",
    "normalized_focal",
    "center_crop_box",
    "center_crop_resize",
    "paste_center",
    "letterbox_box",
    "letterbox_resize",
    "unletterbox",
    "resize_rgb",
    "calibration_pairs",
    "calibrate_pose_scale",
]


# ---------------------------------------------------------------------------------------------
# Camera conversions.
# ---------------------------------------------------------------------------------------------
def camera_pitch(c2w: np.ndarray) -> float:
    """Pitch (radians, positive up) of an OpenGL camera-to-world matrix (habitat's world, y up)."""
    forward = -np.asarray(c2w, dtype=float)[:3, 2]
    return float(math.asin(max(-1.0, min(1.0, forward[1] / max(np.linalg.norm(forward), 1e-12)))))


def relative_camera_matrix(pose: RelativePose, pitch: float = 0.0, scale: float = 1.0) -> np.ndarray:
    """4x4 camera-to-world pose of the target camera expressed in the source camera's frame.

    Both cameras are OpenGL/Blender cameras (look down -z, +y up, +x right) at the same height and
    pitch; the target is ``pose`` away in the body's ground plane (dx right, dy forward, theta CCW).
    With zero pitch this is ``[[R_y(theta), (dx, 0, -dy)], [0, 1]]``. ``scale``: the model's units
    per metre (the translation is multiplied by it; see the module docstring).
    """
    source = camera_to_world(np.zeros(3), 0.0, pitch)
    position, yaw = apply_relative_pose(np.zeros(3), 0.0, pose)
    target = camera_to_world(position, yaw, pitch)
    rel = np.linalg.inv(source) @ target
    rel[:3, 3] *= float(scale)
    return rel


def target_camera_to_world(source_c2w: np.ndarray, pose: RelativePose) -> np.ndarray:
    """World camera-to-world matrix of the camera ``pose`` away from the source camera."""
    source_c2w = np.asarray(source_c2w, dtype=float)
    return source_c2w @ relative_camera_matrix(pose, camera_pitch(source_c2w))


def center_crop_box(width: int, height: int) -> tuple[int, int, int, int]:
    """``(u0, v0, u1, v1)`` of the largest centred square of a ``width`` x ``height`` image."""
    side = min(width, height)
    u0 = (width - side) // 2
    v0 = (height - side) // 2
    return (u0, v0, u0 + side, v0 + side)


def normalized_focal(intrinsics: Intrinsics, framing: str = "letterbox") -> float:
    """Focal length over the side of the model's square: the letterbox's (the frame's longer side)
    or the centre crop's (its shorter side)."""
    if framing == "letterbox":
        side = max(intrinsics.width, intrinsics.height)
    else:
        u0, v0, u1, v1 = center_crop_box(intrinsics.width, intrinsics.height)
        side = u1 - u0
    return float(intrinsics.fy) / float(side)


def letterbox_box(width: int, height: int, size: int | None = None) -> tuple[int, int, int, int]:
    """``(u0, v0, u1, v1)`` of a ``width`` x ``height`` frame centred in the square of its longer
    side, in the pixels of that square resized to ``size`` (None: not resized)."""
    side = max(width, height)
    scale = 1.0 if size is None else size / side
    u0, v0 = (side - width) / 2.0, (side - height) / 2.0
    return (
        int(round(u0 * scale)),
        int(round(v0 * scale)),
        int(round((u0 + width) * scale)),
        int(round((v0 + height) * scale)),
    )


def letterbox_resize(rgb: np.ndarray, size: int = 256) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """``rgb`` padded to a square with black bars and resized to ``size`` x ``size``, and the
    frame's box in that square."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] < 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {rgb.shape}")
    height, width = rgb.shape[:2]
    side = max(width, height)
    canvas = np.zeros((side, side, 3), np.uint8)
    u0, v0, u1, v1 = letterbox_box(width, height)
    canvas[v0:v1, u0:u1] = rgb[:, :, :3]
    return resize_rgb(canvas, size, size), letterbox_box(width, height, size)


def unletterbox(square: np.ndarray, box: tuple[int, int, int, int], width: int, height: int) -> np.ndarray:
    """The frame part (``box``) of a generated square, resized to ``width`` x ``height``."""
    u0, v0, u1, v1 = box
    return resize_rgb(np.ascontiguousarray(np.asarray(square)[v0:v1, u0:u1, :3]).astype(np.uint8), width, height)


def resize_rgb(rgb: np.ndarray, width: int, height: int) -> np.ndarray:
    """Bicubic resize of an (H, W, 3) uint8 image."""
    rgb = np.asarray(rgb)
    if rgb.shape[1] == width and rgb.shape[0] == height:
        return rgb
    return np.asarray(Image.fromarray(rgb).resize((width, height), Image.BICUBIC))


def center_crop_resize(rgb: np.ndarray, size: int = 256) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """The centred square of ``rgb`` resized to ``size`` x ``size``, and the square's box in ``rgb``."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] < 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {rgb.shape}")
    box = center_crop_box(rgb.shape[1], rgb.shape[0])
    u0, v0, u1, v1 = box
    crop = np.ascontiguousarray(rgb[v0:v1, u0:u1, :3]).astype(np.uint8)
    return resize_rgb(crop, size, size), box


def paste_center(square: np.ndarray, box: tuple[int, int, int, int], width: int, height: int) -> np.ndarray:
    """A ``height`` x ``width`` frame with ``square`` resized into ``box`` and black margins."""
    u0, v0, u1, v1 = box
    frame = np.zeros((height, width, 3), np.uint8)
    frame[v0:v1, u0:u1] = resize_rgb(np.asarray(square)[:, :, :3], u1 - u0, v1 - v0)
    return frame


# ---------------------------------------------------------------------------------------------
# The adapter.
# ---------------------------------------------------------------------------------------------
class CVILCheckoutError(InputError, RuntimeError):
    """The model's checkout, script or weights are not where the config says."""


class CVILSamplingError(RuntimeError):
    """The model's sampling script failed or produced no image."""


_MODELS = ("photoconsistent", "polyoculus")

_INSTALL = {
    "photoconsistent": (
        "git clone https://github.com/YorkUCVIL/Photoconsistent-NVS; cd Photoconsistent-NVS; "
        "conda env create -f environment.yaml; put the VQGAN weights at instance-data/taming-32-4-realestate-256.ckpt "
        "and the diffusion weights at instance-data/checkpoints/2000-00000000.pth (links in its README); "
        "pass the checkout as 'checkout' and that env's python as 'python'"
    ),
    "polyoculus": (
        "git clone https://github.com/YorkUCVIL/PolyOculus-NVS; cd PolyOculus-NVS; conda env create -f environment.yaml; "
        "put the VQGAN and diffusion weights in the checkpoint folders its README names; "
        "pass the checkout as 'checkout' and that env's python as 'python'"
    ),
}


@dataclass
class CVILConfig:
    """Where the CVIL model lives and how its sampling script is run."""

    checkout: str = ""
    """Path to the model repository's checkout (the folder holding ``src/`` and ``README.md``)."""
    model: str = "photoconsistent"
    """'photoconsistent' (Photoconsistent-NVS, the paper's model) or 'polyoculus'."""
    python: str = "python"
    """Interpreter of the model's conda env (e.g. ``~/miniconda3/envs/<env>/bin/python``)."""
    gpu: int = 0
    """CUDA device index passed to the script (Photoconsistent-NVS's ``-g``)."""
    steps: int = 2000
    """Photoconsistent-NVS: SDE sampling steps (``-s``; the script's default is 2000)."""
    epoch: int = 2000
    """Photoconsistent-NVS: checkpoint epoch (``-e``), i.e. ``checkpoints/{epoch:04d}-00000000.pth``."""
    polyoculus_config: str = "realestate-multiview_ldm.yaml"
    """PolyOculus: the config under ``src/configs/`` (``-c``)."""
    image_size: int = 256
    """The models' square image side."""
    framing: str = "letterbox"
    """How a non-square frame meets the square model: 'letterbox' (padded, the whole field of view
    kept) or 'crop' (the centred square, the rest black)."""
    pose_scale: float = 1.0
    """Model units per metre, multiplying the translations sent (RealEstate10K's poses have no metric
    scale); calibrate it with :func:`calibrate_pose_scale` (module docstring)."""
    timeout_s: float = 3600.0
    """Longest one sampling run may take, seconds."""
    keep_workdir: bool = False
    """Keep the sampling-spec folder after a run (for debugging)."""


class CVILDiffusionSynthesizer(ViewSynthesizer):
    """ViewSynthesizer that drives a YorkU CVIL diffusion model's checkout (run it on the GPU host).

    Usually served with ``python -m imaginenav.synthesizers.server --synthesizer
    imaginenav.synthesizers.cvil:CVILDiffusionSynthesizer --kwargs '{"checkout": ..., "python": ...}'``
    and used through ``RemoteViewSynthesizer``.
    """

    has_semantics = False

    def __init__(
        self,
        checkout: str | Path | None = None,
        model: str | None = None,
        config: CVILConfig | None = None,
        **overrides,
    ):
        cfg = config or CVILConfig()
        if checkout is not None:
            cfg.checkout = str(checkout)
        if model is not None:
            cfg.model = model
        for key, value in overrides.items():
            if not hasattr(cfg, key):
                raise TypeError(f"unknown CVILConfig field {key!r}")
            setattr(cfg, key, value)
        if cfg.model not in _MODELS:
            raise ValueError(f"model must be one of {_MODELS}, got {cfg.model!r}")
        if cfg.framing not in ("letterbox", "crop"):
            raise ValueError(f"framing must be 'letterbox' or 'crop', got {cfg.framing!r}")
        if not float(cfg.pose_scale) > 0:
            raise ValueError(f"pose_scale must be positive, got {cfg.pose_scale}")
        self.config = cfg
        self.name = f"cvil-{cfg.model}"
        self._check_checkout()

    # -- checks --------------------------------------------------------------------------------
    def _missing(self, what: str) -> CVILCheckoutError:
        return CVILCheckoutError(f"{self.config.model}: {what}; to set it up: {_INSTALL[self.config.model]}")

    def _check_checkout(self) -> None:
        root = Path(self.config.checkout).expanduser()
        if not self.config.checkout or not root.is_dir():
            raise self._missing(f"checkout folder {str(root)!r} not found")
        src = root / "src"
        if self.config.model == "photoconsistent":
            needed = [
                src / "scripts" / "sample-trajectory.py",
                root / "instance-data" / "taming-32-4-realestate-256.ckpt",
                root / "instance-data" / "checkpoints" / f"{self.config.epoch:04d}-00000000.pth",
            ]
        else:
            needed = [
                src / "scripts" / "sample-from-spec.py",
                src / "scripts" / "encode-latent.py",
                src / "configs" / self.config.polyoculus_config,
            ]
        for path in needed:
            if not path.exists():
                raise self._missing(f"{path} not found")
        self.root = root

    def _polyoculus_instance_dir(self) -> Path:
        text = (self.root / "src" / "configs" / self.config.polyoculus_config).read_text()
        match = re.search(r"^instance_data_dir:\s*['\"]?([^'\"\n]+?)['\"]?\s*$", text, re.MULTILINE)
        if not match:
            raise self._missing(f"no instance_data_dir in {self.config.polyoculus_config}")
        return (self.root / "src" / match.group(1)).resolve()

    # -- ViewSynthesizer ------------------------------------------------------------------------
    def imagine(self, view: View, pose: RelativePose) -> View:
        return self.imagine_batch([view], [pose])[0]

    def imagine_batch(self, views: Sequence[View], poses: Sequence[RelativePose]) -> list[View]:
        if len(views) != len(poses):
            raise ValueError(f"{len(views)} views but {len(poses)} poses")
        if not views:
            return []
        cfg = self.config
        focal = normalized_focal(views[0].intrinsics, cfg.framing)
        if any(abs(normalized_focal(v.intrinsics, cfg.framing) - focal) > 1e-6 for v in views):
            raise ValueError("all views of one batch must share intrinsics (the spec has one focal_y)")
        frame = letterbox_resize if cfg.framing == "letterbox" else center_crop_resize
        squares, boxes = zip(*(frame(v.rgb, cfg.image_size) for v in views))
        relatives = [relative_camera_matrix(p, camera_pitch(v.camera_to_world), cfg.pose_scale) for v, p in zip(views, poses)]
        if cfg.model == "photoconsistent":
            images = self._run_photoconsistent(list(squares), relatives, focal)
        else:
            images = self._run_polyoculus(list(squares), relatives, focal)
        out = []
        for view, pose, image, box in zip(views, poses, images, boxes):
            if cfg.framing == "letterbox":
                rgb, valid = unletterbox(image, box, view.width, view.height), [0, 0, view.width, view.height]
            else:
                rgb, valid = paste_center(image, box, view.width, view.height), list(box)
            out.append(
                View(
                    rgb=rgb,
                    # No depth: diffusion gives no geometry, so no pixel has a reading (NaN), rather
                    # than zeros, which read as an obstacle at 0 m.
                    depth=np.full((view.height, view.width), np.nan, np.float32),
                    intrinsics=view.intrinsics,
                    camera_to_world=target_camera_to_world(view.camera_to_world, pose),
                    depth_range=view.depth_range,
                    heading_offset=view.heading_offset,
                    meta={
                        "synthesizer": self.name,
                        "pose": pose.to_dict(),
                        "valid_box": valid,
                        "has_depth": False,
                        "pose_scale": float(cfg.pose_scale),
                        "framing": cfg.framing,
                    },
                )
            )
        return out

    # -- runners --------------------------------------------------------------------------------
    def _run(self, args: list[str]) -> None:
        cmd = [self.config.python, *args]
        logger.info("running %s in %s", " ".join(cmd), self.root / "src")
        try:
            done = subprocess.run(cmd, cwd=self.root / "src", capture_output=True, text=True, timeout=self.config.timeout_s)
        except FileNotFoundError as exc:
            raise self._missing(f"interpreter {self.config.python!r} not found") from exc
        except subprocess.TimeoutExpired as exc:
            raise CVILSamplingError(f"{self.config.model} sampling ran past {self.config.timeout_s:.0f} s") from exc
        if done.returncode != 0:
            tail = (done.stderr or done.stdout or "").strip().splitlines()[-1:] or ["(no output)"]
            raise CVILSamplingError(f"{self.config.model} script {args[0]} failed (exit {done.returncode}): {tail[0]}")

    @staticmethod
    def _read_images(folder: Path, indices: Sequence[int]) -> list[np.ndarray]:
        images = []
        for idx in indices:
            path = folder / f"{idx:04d}.png"
            if not path.is_file():
                raise CVILSamplingError(f"sampling produced no image {path}")
            images.append(np.asarray(Image.open(path).convert("RGB")))
        return images

    def _run_photoconsistent(self, crops: list[np.ndarray], relatives: list[np.ndarray], focal: float) -> list[np.ndarray]:
        run = f"imaginenav-{uuid.uuid4().hex[:12]}"
        workdir = self.root / "instance-data" / run
        try:
            (workdir / "init-ims").mkdir(parents=True)
            (workdir / "samples").mkdir()
            poses, dependencies, order = [], [], []
            for k, (crop, rel) in enumerate(zip(crops, relatives)):
                Image.fromarray(crop).save(workdir / "init-ims" / f"{2 * k:04d}.png")
                poses += [np.eye(4).tolist(), rel.tolist()]
                dependencies += [None, [2 * k]]
                order.append(2 * k + 1)
            spec = {"focal_y": focal, "poses": poses, "dependencies": dependencies, "generation_order": order}
            (workdir / "sampling-spec.json").write_text(json.dumps(spec))
            self._run(
                [
                    "scripts/sample-trajectory.py",
                    "-o",
                    run,
                    "-s",
                    str(self.config.steps),
                    "-e",
                    str(self.config.epoch),
                    "-g",
                    str(self.config.gpu),
                ]
            )
            return self._read_images(workdir / "samples" / "00000000" / "images", order)
        finally:
            if not self.config.keep_workdir:
                shutil.rmtree(workdir, ignore_errors=True)

    def _run_polyoculus(self, crops: list[np.ndarray], relatives: list[np.ndarray], focal: float) -> list[np.ndarray]:
        run = f"imaginenav-{uuid.uuid4().hex[:12]}"
        rundir = self._polyoculus_instance_dir() / run
        scene = rundir / "scenes" / "0000"
        try:
            (scene / "observed" / "images").mkdir(parents=True)
            poses, sets, conditioning = [], [], []
            for k, (crop, rel) in enumerate(zip(crops, relatives)):
                Image.fromarray(crop).save(scene / "observed" / "images" / f"{2 * k:04d}.png")
                poses += [np.eye(4).tolist(), rel.tolist()]
                sets.append([2 * k + 1])
                conditioning.append([2 * k])
            spec = {
                "focal_y": focal,
                "poses": poses,
                "generation_sets": sets,
                "generation_sets_conditioning": conditioning,
            }
            (scene / "sampling-spec.json").write_text(json.dumps(spec))
            self._run(["scripts/encode-latent.py", "-c", self.config.polyoculus_config, "-o", run])
            self._run(["scripts/sample-from-spec.py", "-c", self.config.polyoculus_config, "-o", run, "-s", "0"])
            return self._read_images(scene / "samples" / "0000" / "images", [s[0] for s in sets])
        finally:
            if not self.config.keep_workdir:
                shutil.rmtree(rundir, ignore_errors=True)


# ---------------------------------------------------------------------------------------------
# Calibrating the pose scale.
# ---------------------------------------------------------------------------------------------
def calibration_pairs(
    render_pose: Callable[..., list[View]],
    starts: Sequence[tuple[Sequence[float], float]],
    distances: Sequence[float] = (0.5, 1.0, 2.0, 3.0),
) -> list[tuple[View, RelativePose, View]]:
    """``(source view, pose, true target view)`` for each start ``(position, yaw)`` and distance:
    the target ``d`` metres straight ahead, both rendered by ``render_pose(position, yaw)`` (a
    ``PoseRenderer``'s; positions are floor points, the cameras at camera height above them)."""
    pairs = []
    for position, yaw in starts:
        source = render_pose(position, yaw)[0]
        for d in distances:
            pose = RelativePose(0.0, float(d), 0.0)
            ahead, ahead_yaw = apply_relative_pose(np.asarray(position, dtype=float), float(yaw), pose)
            pairs.append((source, pose, render_pose(ahead, ahead_yaw)[0]))
    return pairs


def _grey_psnr(a: np.ndarray, b: np.ndarray) -> float:
    ga = np.asarray(a, dtype=np.float64)[..., :3].mean(axis=-1)
    gb = np.asarray(b, dtype=np.float64)[..., :3].mean(axis=-1)
    mse = float(np.mean((ga - gb) ** 2))
    return 100.0 if mse <= 1e-12 else 10.0 * math.log10(255.0**2 / mse)


def calibrate_pose_scale(
    synthesizer: CVILDiffusionSynthesizer | Any,
    pairs: Sequence[tuple[View, RelativePose, View]],
    scales: Sequence[float] = tuple(float(s) for s in np.geomspace(0.25, 4.0, 9)),
) -> dict[str, Any]:
    """The ``pose_scale`` whose imagined targets best match the true ones (mean grey PSNR over
    ``pairs``), with the score of every scale tried; the synthesizer's scale is restored after.

    ``synthesizer``: anything with a ``config.pose_scale`` and ``imagine_batch(views, poses)``."""
    if not pairs:
        raise ValueError("calibrate_pose_scale needs at least one (source, pose, target) pair")
    sources = [p[0] for p in pairs]
    poses = [p[1] for p in pairs]
    saved = synthesizer.config.pose_scale
    curve: dict[float, float] = {}
    try:
        for scale in scales:
            synthesizer.config.pose_scale = float(scale)
            imagined = synthesizer.imagine_batch(sources, poses)
            curve[float(scale)] = float(np.mean([_grey_psnr(v.rgb, t.rgb) for v, (_, _, t) in zip(imagined, pairs)]))
    finally:
        synthesizer.config.pose_scale = saved
    best = max(curve, key=lambda s: curve[s])
    logger.info("pose scale calibration: best %.3g (PSNR %.2f dB) of %s", best, curve[best], curve)
    return {"pose_scale": best, "psnr_db": curve[best], "curve": curve, "pairs": len(pairs)}
