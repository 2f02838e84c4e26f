"""A view synthesizer on another machine (a GPU host), over a small HTTP + JSON protocol.

Protocol, version 1 (``imaginenav.synthesizers.server`` is the reference server)::

    GET  /v1/health
      -> 200 {"ok": true, "model": "<name>", "has_semantics": <bool>}

    POST /v1/imagine
      {"requests": [{
          "image":      "<base64 PNG, RGB, H x W>",
          "intrinsics": {"width": W, "height": H, "fx": .., "fy": .., "cx": .., "cy": ..},
          "pose":       {"dx": <m, right>, "dy": <m, forward>, "theta": <rad, CCW>},
          "depth":      "<base64 .npy, float16 (H, W), metres>" | null,
          "pitch":      <rad, camera pitch, positive up; optional, default 0>,
          "depth_range": [min, max]   (optional, default [0.5, 5.0])
      }, ...]}
      -> 200 {"images":   ["<base64 PNG>", ...],            one per request, in order
              "semantic": [{"semantic": "<base64 .npy int32 (h, w)>" | null,
                            "category": "<base64 .npy int32 (h, w)>" | null} | null, ...] | null,
              "valid_boxes": [[u0, v0, u1, v1] | null, ...]  (optional)}
      -> 4xx/5xx {"error": "<one line>"}

``pose`` is the target camera's pose relative to the source camera, in our frames
(``core.geometry``: dx right, dy forward, theta counter-clockwise). A returned image covers the
same field of view as its source image (same intrinsics up to scale); it may have another size
(a diffusion model returns 256 x 256 of its centre crop pasted back, say) and the client resizes it
to the source's. ``valid_boxes`` marks, in the returned image's pixels, where it was generated.
``.npy`` payloads are read with ``allow_pickle=False``.

Client: ``RemoteViewSynthesizer(url, timeout_s=30.0, batch_size=6)``. A server that is down, slow
(no complete answer within ``timeout_s`` per request) or answers an error raises
``SynthesizerServerError`` with a one-line message.
"""

from __future__ import annotations

import base64
import http.client
import io
import json
import logging
import time
from collections.abc import Mapping, Sequence
from typing import Any
from urllib.parse import urlsplit

import numpy as np
from PIL import Image

from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.geometry import RelativePose
from imaginenav.core.protocols import ViewSynthesizer
from imaginenav.core.types import View
from imaginenav.synthesizers.cvil import camera_pitch, resize_rgb, target_camera_to_world

logger = logging.getLogger(__name__)

__all__ = [
    "RemoteViewSynthesizer",
    "SynthesizerServerError",
    "encode_png",
    "decode_png",
    "encode_npy",
    "decode_npy",
    "PROTOCOL_PREFIX",
]

PROTOCOL_PREFIX = "/v1"


class SynthesizerServerError(RuntimeError):
    """The remote synthesizer is unreachable, too slow, or answered an error."""


# ---------------------------------------------------------------------------------------------
# Payload encodings, shared with the server.
# ---------------------------------------------------------------------------------------------
def encode_png(rgb: np.ndarray) -> str:
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(np.asarray(rgb)[:, :, :3]).astype(np.uint8)).save(buf, format="PNG", compress_level=1)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def decode_png(text: str) -> np.ndarray:
    try:
        image = Image.open(io.BytesIO(base64.b64decode(text, validate=True)))
        return np.asarray(image.convert("RGB"))
    except Exception as exc:  # noqa: BLE001 - any decoding failure is one clear error
        raise ValueError(f"not a base64 PNG image ({exc})") from exc


def encode_npy(array: np.ndarray, dtype: Any = None) -> str:
    buf = io.BytesIO()
    np.save(buf, np.asarray(array, dtype=dtype), allow_pickle=False)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def decode_npy(text: str) -> np.ndarray:
    try:
        return np.load(io.BytesIO(base64.b64decode(text, validate=True)), allow_pickle=False)
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"not a base64 .npy array ({exc})") from exc


def _resize_labels(labels: np.ndarray, width: int, height: int) -> np.ndarray:
    labels = np.asarray(labels)
    if labels.ndim == 3:
        labels = labels[:, :, 0]
    if labels.shape == (height, width):
        return labels.astype(np.int32)
    rows = (np.arange(height) * labels.shape[0] / height).astype(int)
    cols = (np.arange(width) * labels.shape[1] / width).astype(int)
    return labels[rows][:, cols].astype(np.int32)


# ---------------------------------------------------------------------------------------------
# The client.
# ---------------------------------------------------------------------------------------------
class RemoteViewSynthesizer(ViewSynthesizer):
    """ViewSynthesizer that sends (view, pose) pairs to a server speaking the protocol above."""

    def __init__(
        self,
        url: str,
        timeout_s: float = 30.0,
        batch_size: int = 6,
        check_health: bool = True,
        send_depth: bool = True,
    ):
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        parts = urlsplit(url if "://" in url else f"http://{url}")
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise ValueError(f"synthesizer url must look like http://host:port, got {url!r}")
        self.url = f"{parts.scheme}://{parts.netloc}"
        base_path = parts.path.rstrip("/")
        if base_path.endswith(PROTOCOL_PREFIX):
            base_path = base_path[: -len(PROTOCOL_PREFIX)]
        self._base_path = base_path
        self._scheme, self._host, self._port = parts.scheme, parts.hostname, parts.port
        self.timeout_s = float(timeout_s)
        self.batch_size = int(batch_size)
        self.send_depth = send_depth
        self.model = "unknown"
        self.has_semantics = False
        if check_health:
            info = self.health()
            self.model = str(info.get("model", "unknown"))
            self.has_semantics = bool(info.get("has_semantics", False))

    # -- transport -----------------------------------------------------------------------------
    def _request(self, method: str, path: str, payload: dict | None = None) -> dict:
        full_path = f"{self._base_path}{PROTOCOL_PREFIX}{path}"
        where = f"{self.url}{full_path}"
        body = json.dumps(payload).encode("utf-8") if payload is not None else None
        deadline = time.monotonic() + self.timeout_s
        conn_cls = http.client.HTTPSConnection if self._scheme == "https" else http.client.HTTPConnection
        conn = conn_cls(self._host, self._port, timeout=self.timeout_s)
        try:
            headers = {"Content-Type": "application/json", "Accept": "application/json"}
            conn.request(method, full_path, body=body, headers=headers)
            if conn.sock is not None:
                conn.sock.settimeout(max(deadline - time.monotonic(), 1e-3))
            response = conn.getresponse()
            chunks = []
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError()
                if conn.sock is not None:
                    conn.sock.settimeout(remaining)
                chunk = response.read(1 << 16)
                if not chunk:
                    break
                chunks.append(chunk)
            raw = b"".join(chunks)
        except TimeoutError:
            raise SynthesizerServerError(f"synthesizer server {where} did not answer within {self.timeout_s:g} s") from None
        except ConnectionRefusedError:
            raise SynthesizerServerError(f"synthesizer server {where} is not reachable (connection refused)") from None
        except OSError as exc:
            raise SynthesizerServerError(f"synthesizer server {where} is not reachable ({exc})") from None
        except http.client.HTTPException as exc:
            raise SynthesizerServerError(f"synthesizer server {where} broke the connection ({exc!r})") from None
        finally:
            conn.close()
        try:
            reply = json.loads(raw.decode("utf-8")) if raw else {}
        except (UnicodeDecodeError, json.JSONDecodeError):
            reply = None
        if response.status != 200:
            message = reply.get("error") if isinstance(reply, dict) else None
            raise SynthesizerServerError(f"synthesizer server {where} answered HTTP {response.status}: {message or raw[:200]!r}")
        if not isinstance(reply, dict):
            raise SynthesizerServerError(f"synthesizer server {where} sent a reply that is not a JSON object")
        return reply

    def health(self) -> dict:
        """The server's ``/v1/health`` answer."""
        reply = self._request("GET", "/health")
        if not reply.get("ok", False):
            raise SynthesizerServerError(f"synthesizer server {self.url} reports not ok: {reply}")
        return reply

    # -- ViewSynthesizer -----------------------------------------------------------------------
    def imagine(self, view: View, pose: RelativePose) -> View:
        return self.imagine_batch([view], [pose])[0]

    def imagine_batch(self, views: Sequence[View], poses: Sequence[RelativePose]) -> list[View]:
        if len(views) != len(poses):
            raise ValueError(f"{len(views)} views but {len(poses)} poses")
        out: list[View] = []
        for start in range(0, len(views), self.batch_size):
            chunk_views = views[start : start + self.batch_size]
            chunk_poses = poses[start : start + self.batch_size]
            out.extend(self._imagine_chunk(chunk_views, chunk_poses))
        return out

    def _encode_request(self, view: View, pose: RelativePose) -> dict:
        request = {
            "image": encode_png(view.rgb),
            "intrinsics": view.intrinsics.to_dict(),
            "pose": pose.to_dict(),
            "depth": encode_npy(view.depth, np.float16) if (self.send_depth and view.depth is not None) else None,
            "pitch": camera_pitch(view.camera_to_world),
            "depth_range": [float(view.depth_range[0]), float(view.depth_range[1])],
        }
        return request

    def _imagine_chunk(self, views: Sequence[View], poses: Sequence[RelativePose]) -> list[View]:
        reply = self._request("POST", "/imagine", {"requests": [self._encode_request(v, p) for v, p in zip(views, poses)]})
        images = reply.get("images")
        if not isinstance(images, list) or len(images) != len(views):
            got = len(images) if isinstance(images, list) else type(images).__name__
            raise SynthesizerServerError(f"synthesizer server {self.url} returned {got} images for {len(views)} requests")
        semantic = reply.get("semantic")
        boxes = reply.get("valid_boxes") or [None] * len(views)
        out = []
        for i, (view, pose, image_b64) in enumerate(zip(views, poses, images)):
            try:
                rgb = decode_png(image_b64)
            except ValueError as exc:
                raise SynthesizerServerError(f"synthesizer server {self.url} image {i}: {exc}") from None
            returned_hw = rgb.shape[:2]
            rgb = resize_rgb(rgb, view.width, view.height)
            sem = cat = None
            entry = semantic[i] if isinstance(semantic, list) and i < len(semantic) else None
            if isinstance(entry, dict):
                try:
                    if entry.get("semantic") is not None:
                        sem = _resize_labels(decode_npy(entry["semantic"]), view.width, view.height)
                    if entry.get("category") is not None:
                        cat = _resize_labels(decode_npy(entry["category"]), view.width, view.height)
                except ValueError as exc:
                    raise SynthesizerServerError(f"synthesizer server {self.url} semantic {i}: {exc}") from None
            meta: dict[str, Any] = {"synthesizer": f"remote:{self.model}", "pose": pose.to_dict(), "has_depth": False}
            box = boxes[i] if i < len(boxes) else None
            if box is not None:
                sx, sy = view.width / returned_hw[1], view.height / returned_hw[0]
                meta["valid_box"] = [
                    int(round(box[0] * sx)),
                    int(round(box[1] * sy)),
                    int(round(box[2] * sx)),
                    int(round(box[3] * sy)),
                ]
            out.append(
                View(
                    rgb=rgb,
                    # No depth comes back: no pixel has a reading (NaN; meta["has_depth"] is False).
                    depth=np.full((view.height, view.width), np.nan, np.float32),
                    intrinsics=view.intrinsics,
                    camera_to_world=target_camera_to_world(view.camera_to_world, pose),
                    semantic=sem,
                    category=cat,
                    depth_range=view.depth_range,
                    heading_offset=view.heading_offset,
                    meta=meta,
                )
            )
        return out


# -- building from options (compose registry entry) --
def build_remote_synthesizer(options: Mapping[str, Any], ctx: BuildContext) -> RemoteViewSynthesizer:
    """The ``remote`` synthesizer: ``options`` are its keyword arguments (``url``, ...)."""
    return RemoteViewSynthesizer(**keyword_options(RemoteViewSynthesizer, options))
