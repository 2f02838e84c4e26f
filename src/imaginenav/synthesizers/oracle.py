"""The oracle synthesizer: the real view at the proposed pose, rendered by the simulator.

The paper's upper bound ("w/o NVS": the observation at the pose Where2Imagine predicts). The
synthesizer never imports a simulator: it calls ``render_episode_pose(position, yaw,
heading_offsets=(0,), pitch)`` on whatever ``core.protocols.EpisodePoseRenderer`` it is given (every
``envs.base.NavEnv`` is one). It is usually built before the env, so it is ``EnvBound``:
``bind(env)`` attaches it later.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from imaginenav.core.body import CAMERA_HEIGHT
from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.geometry import RelativePose
from imaginenav.core.protocols import EnvBound, EpisodePoseRenderer, ViewSynthesizer
from imaginenav.core.types import View
from imaginenav.synthesizers.warp import camera_yaw_pitch, target_camera_pose

__all__ = ["OracleSynthesizer", "OracleNotBoundError"]


class OracleNotBoundError(RuntimeError):
    """The oracle synthesizer was asked to imagine before a renderer was bound to it."""


class OracleSynthesizer(ViewSynthesizer, EnvBound):
    """Renders the true view at ``pose`` relative to a source view's camera (episode frame)."""

    has_semantics = True
    name = "oracle"

    def __init__(self, renderer: EpisodePoseRenderer | None = None, camera_height: float | None = None) -> None:
        """``camera_height``: metres above the agent's floor position; by default the renderer's
        ``camera_spec.camera_height`` (habitat's ObjectNav 0.88 until one is bound)."""
        self._renderer: EpisodePoseRenderer | None = None
        self._camera_height = camera_height
        if renderer is not None:
            self.bind(renderer)

    def bind(self, env: EpisodePoseRenderer) -> None:
        """Attach the renderer (usually the env)."""
        if not isinstance(env, EpisodePoseRenderer):
            raise TypeError(
                f"OracleSynthesizer needs an EpisodePoseRenderer (camera_spec and render_episode_pose(position, yaw, "
                f"heading_offsets, pitch)); got {type(env).__name__}"
            )
        self._renderer = env

    @property
    def camera_height(self) -> float:
        if self._camera_height is not None:
            return self._camera_height
        if self._renderer is None:
            return CAMERA_HEIGHT
        return float(self._renderer.camera_spec.camera_height)

    def target_pose(self, view: View, pose: RelativePose) -> tuple[np.ndarray, float, float]:
        """Agent floor position (episode frame), camera heading and pitch of the imagined camera."""
        matrix = target_camera_pose(view.camera_to_world, pose)
        yaw, pitch = camera_yaw_pitch(matrix)
        position = matrix[:3, 3] - np.array([0.0, self.camera_height, 0.0])
        return position, yaw, pitch

    def imagine(self, view: View, pose: RelativePose) -> View:
        if self._renderer is None:
            raise OracleNotBoundError("OracleSynthesizer has no renderer: call bind(env) before imagine()")
        if not all(math.isfinite(v) for v in pose.as_tuple()):
            raise ValueError(f"pose has non-finite values: {pose}")
        position, yaw, pitch = self.target_pose(view, pose)
        rendered = self._renderer.render_episode_pose(position, yaw, heading_offsets=(0.0,), pitch=pitch)
        if len(rendered) != 1:
            raise RuntimeError(f"render_episode_pose returned {len(rendered)} views for one heading offset")
        out = rendered[0]
        meta = dict(out.meta)
        meta.update(
            synthesizer=self.name,
            pose=pose.to_dict(),
            source_camera_to_world=np.asarray(view.camera_to_world, dtype=float).copy(),
            source_heading_offset=float(view.heading_offset),
            hole_fraction=0.0,
        )
        # The imagined camera's heading relative to the body at the time of the source view.
        return out.with_(heading_offset=float(view.heading_offset + pose.theta), meta=meta)


# -- building from options (compose registry entry) --
def build_oracle_synthesizer(options: Mapping[str, Any], ctx: BuildContext) -> OracleSynthesizer:
    """The ``oracle`` synthesizer, bound to the env it renders the true views of."""
    synth = OracleSynthesizer(
        camera_height=ctx.camera_spec.camera_height,
        **keyword_options(OracleSynthesizer, options, given=("camera_height", "renderer")),
    )
    if ctx.env is not None:
        synth.bind(ctx.env)
    return synth
