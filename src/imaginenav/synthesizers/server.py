"""Reference server of the remote view-synthesis protocol (``imaginenav.synthesizers.remote``).

Serve any in-process ``ViewSynthesizer`` (a diffusion model on a GPU host, say) to
``RemoteViewSynthesizer`` clients::

    python -m imaginenav.synthesizers.server \\
        --synthesizer imaginenav.synthesizers.cvil:CVILDiffusionSynthesizer \\
        --kwargs '{"checkout": "/opt/Photoconsistent-NVS", "python": "/opt/conda/envs/nvs/bin/python"}' \\
        --host 0.0.0.0 --port 8000

    # from Python (tests, notebooks)
    server = serve_synthesizer(my_synth, port=0)   # a free port
    client = RemoteViewSynthesizer(server.url)
    ...
    server.shutdown()

Calls into the synthesizer are serialised by a lock (models on one GPU are rarely thread-safe);
HTTP requests are served by threads, so ``/v1/health`` answers while a batch is being imagined.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
from collections.abc import Mapping, Sequence
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np

from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.protocols import ViewSynthesizer
from imaginenav.core.registry import load_object
from imaginenav.core.types import Intrinsics, View
from imaginenav.synthesizers.remote import PROTOCOL_PREFIX, decode_npy, decode_png, encode_npy, encode_png

logger = logging.getLogger(__name__)

__all__ = ["SynthesizerServer", "serve_synthesizer", "decode_request", "main"]

MAX_REQUEST_BYTES = 512 * 1024 * 1024


class BadRequest(ValueError):
    """A request that does not follow the protocol (answered with HTTP 400)."""


def _number(mapping: Mapping[str, Any], key: str, where: str) -> float:
    if key not in mapping:
        raise BadRequest(f"{where}: missing {key!r}")
    value = mapping[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BadRequest(f"{where}: {key!r} must be a number, got {value!r}")
    return float(value)


def decode_request(item: Any, index: int = 0) -> tuple[View, RelativePose]:
    """One protocol request -> (source View in its own camera frame, relative pose)."""
    where = f"request {index}"
    if not isinstance(item, Mapping):
        raise BadRequest(f"{where}: must be a JSON object")
    try:
        rgb = decode_png(item.get("image", ""))
    except ValueError as exc:
        raise BadRequest(f"{where}: 'image' is {exc}") from None
    intr = item.get("intrinsics")
    if not isinstance(intr, Mapping):
        raise BadRequest(f"{where}: 'intrinsics' must be an object with width, height, fx, fy, cx, cy")
    intrinsics = Intrinsics(
        int(_number(intr, "width", where)),
        int(_number(intr, "height", where)),
        _number(intr, "fx", where),
        _number(intr, "fy", where),
        _number(intr, "cx", where),
        _number(intr, "cy", where),
    )
    if (intrinsics.height, intrinsics.width) != rgb.shape[:2]:
        raise BadRequest(
            f"{where}: intrinsics are {intrinsics.width}x{intrinsics.height} but the image is {rgb.shape[1]}x{rgb.shape[0]}"
        )
    pose_d = item.get("pose")
    if not isinstance(pose_d, Mapping):
        raise BadRequest(f"{where}: 'pose' must be an object with dx, dy, theta")
    pose = RelativePose(_number(pose_d, "dx", where), _number(pose_d, "dy", where), _number(pose_d, "theta", where))
    depth_range = item.get("depth_range") or [0.5, 5.0]
    if not (isinstance(depth_range, Sequence) and len(depth_range) == 2):
        raise BadRequest(f"{where}: 'depth_range' must be [min, max]")
    if item.get("depth") is not None:
        try:
            depth = np.asarray(decode_npy(item["depth"]), dtype=np.float32)
        except ValueError as exc:
            raise BadRequest(f"{where}: 'depth' is {exc}") from None
        depth = depth.reshape(depth.shape[:2]) if depth.ndim == 3 and depth.shape[2] == 1 else depth
        if depth.shape != rgb.shape[:2]:
            raise BadRequest(f"{where}: depth is {depth.shape} but the image is {rgb.shape[:2]}")
    else:
        depth = np.zeros(rgb.shape[:2], np.float32)
    pitch = float(item.get("pitch") or 0.0)
    view = View(
        rgb=rgb,
        depth=depth,
        intrinsics=intrinsics,
        camera_to_world=camera_to_world(np.zeros(3), 0.0, pitch),
        depth_range=(float(depth_range[0]), float(depth_range[1])),
        meta={"source": "remote request"},
    )
    return view, pose


def _imagine_all(synth: ViewSynthesizer, views: list[View], poses: list[RelativePose]) -> list[View]:
    out = list(synth.imagine_batch(views, poses))
    if len(out) != len(views):
        raise RuntimeError(f"synthesizer returned {len(out)} views for {len(views)} requests")
    return out


def _encode_reply(synth: ViewSynthesizer, views: list[View]) -> dict:
    reply: dict[str, Any] = {"images": [encode_png(v.rgb) for v in views], "semantic": None}
    if synth.has_semantics:
        reply["semantic"] = [
            {
                "semantic": encode_npy(v.semantic, np.int32) if v.semantic is not None else None,
                "category": encode_npy(v.category, np.int32) if v.category is not None else None,
            }
            for v in views
        ]
    boxes = [v.meta.get("valid_box") for v in views]
    if any(b is not None for b in boxes):
        reply["valid_boxes"] = [list(map(int, b)) if b is not None else None for b in boxes]
    return reply


class _Handler(BaseHTTPRequestHandler):
    server: _HTTPServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - stdlib's name
        logger.debug("%s %s", self.address_string(), format % args)

    def _send(self, status: int, payload: dict) -> None:
        body = json.dumps(payload).encode("utf-8")
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        # One request per connection: an error answered before the body was read leaves no stray bytes.
        self.send_header("Connection", "close")
        self.close_connection = True
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self) -> None:  # noqa: N802 - stdlib's name
        if self.path.rstrip("/") != f"{PROTOCOL_PREFIX}/health":
            self._send(HTTPStatus.NOT_FOUND, {"error": f"no such endpoint {self.path!r}; use GET {PROTOCOL_PREFIX}/health"})
            return
        synth = self.server.synthesizer
        self._send(
            HTTPStatus.OK,
            {
                "ok": True,
                # A display name only (no capability): a synthesizer without one is named by its class.
                "model": str(getattr(synth, "name", type(synth).__name__)),
                "has_semantics": bool(synth.has_semantics),
            },
        )

    def do_POST(self) -> None:  # noqa: N802
        if self.path.rstrip("/") != f"{PROTOCOL_PREFIX}/imagine":
            self._send(HTTPStatus.NOT_FOUND, {"error": f"no such endpoint {self.path!r}; use POST {PROTOCOL_PREFIX}/imagine"})
            return
        try:
            length = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            length = -1
        if length <= 0 or length > MAX_REQUEST_BYTES:
            self._send(HTTPStatus.BAD_REQUEST, {"error": f"request body must have a Content-Length in 1..{MAX_REQUEST_BYTES}"})
            return
        try:
            payload = json.loads(self.rfile.read(length).decode("utf-8"))
            if not isinstance(payload, Mapping) or not isinstance(payload.get("requests"), list):
                raise BadRequest("body must be a JSON object with a 'requests' list")
            decoded = [decode_request(item, i) for i, item in enumerate(payload["requests"])]
        except (BadRequest, json.JSONDecodeError, UnicodeDecodeError) as exc:
            self._send(HTTPStatus.BAD_REQUEST, {"error": str(exc).splitlines()[0] if str(exc) else type(exc).__name__})
            return
        views = [v for v, _ in decoded]
        poses = [p for _, p in decoded]
        try:
            with self.server.lock:
                imagined = _imagine_all(self.server.synthesizer, views, poses) if views else []
            reply = _encode_reply(self.server.synthesizer, imagined)
        except Exception as exc:  # noqa: BLE001 - the client gets the one-line reason
            logger.exception("synthesizer failed on a batch of %d", len(views))
            self._send(
                HTTPStatus.INTERNAL_SERVER_ERROR,
                {"error": f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"},
            )
            return
        self._send(HTTPStatus.OK, reply)


class _HTTPServer(ThreadingHTTPServer):
    daemon_threads = True
    block_on_close = False

    def __init__(self, address: tuple[str, int], synthesizer: ViewSynthesizer):
        super().__init__(address, _Handler)
        self.synthesizer = synthesizer
        self.lock = threading.Lock()

    def handle_error(self, request: Any, client_address: Any) -> None:
        # A client that gave up (timeout) closes its socket; that is not the server's error.
        exc = sys.exc_info()[1]
        if isinstance(exc, (BrokenPipeError, ConnectionResetError)):
            logger.info("client %s went away before its answer was sent", client_address)
        else:
            logger.exception("error serving %s", client_address)


class SynthesizerServer:
    """A running protocol server: ``url``, ``port``, ``shutdown()``; also a context manager."""

    def __init__(self, httpd: _HTTPServer, thread: threading.Thread):
        self._httpd = httpd
        self._thread = thread
        host, port = httpd.server_address[:2]
        self.host = str(host)
        self.port = int(port)
        shown = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        self.url = f"http://{shown}:{self.port}"

    def shutdown(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=5.0)

    def __enter__(self) -> SynthesizerServer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.shutdown()


def serve_synthesizer(synth: ViewSynthesizer, host: str = "127.0.0.1", port: int = 0) -> SynthesizerServer:
    """Serve ``synth`` on ``host:port`` (0: a free port) from a background thread.

    ``TypeError`` when ``synth`` is not a ``ViewSynthesizer`` (``has_semantics``, ``imagine``,
    ``imagine_batch``: subclass the Protocol for the default ``imagine_batch``)."""
    if not isinstance(synth, ViewSynthesizer):
        raise TypeError(
            f"{type(synth).__name__} is not a ViewSynthesizer: it needs has_semantics, imagine(view, pose) and "
            f"imagine_batch(views, poses) (subclass imaginenav.core.protocols.ViewSynthesizer for the default imagine_batch)"
        )
    httpd = _HTTPServer((host, port), synth)
    thread = threading.Thread(target=httpd.serve_forever, name="synthesizer-server", daemon=True)
    thread.start()
    server = SynthesizerServer(httpd, thread)
    logger.info("serving %s at %s", type(synth).__name__, server.url)
    return server


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m imaginenav.synthesizers.server",
        description="Serve a ViewSynthesizer over the imaginenav remote protocol (GET /v1/health, POST /v1/imagine).",
    )
    parser.add_argument("--synthesizer", required=True, help="the synthesizer class or factory, as 'package.module:Name'")
    parser.add_argument("--kwargs", default="{}", help="JSON object of keyword arguments for it")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0 for all)")
    parser.add_argument("--port", type=int, default=8000, help="port to listen on (0: a free one)")
    parser.add_argument("-v", "--verbose", action="count", default=0)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        kwargs = json.loads(args.kwargs)
        if not isinstance(kwargs, dict):
            raise ValueError("must be a JSON object")
    except ValueError as exc:
        print(f"error: --kwargs is not a JSON object ({exc})", file=sys.stderr)
        return 2
    try:
        factory = load_object(args.synthesizer)
        synth = factory(**kwargs)
    except Exception as exc:  # noqa: BLE001 - one line for the operator
        print(f"error: cannot create {args.synthesizer}: {exc}", file=sys.stderr)
        return 2
    try:
        server = serve_synthesizer(synth, args.host, args.port)
    except TypeError as exc:
        print(f"error: cannot serve {args.synthesizer}: {exc}", file=sys.stderr)
        return 2
    print(f"serving {args.synthesizer} at {server.url}{PROTOCOL_PREFIX} (Ctrl-C to stop)", flush=True)
    try:
        server._thread.join()
    except KeyboardInterrupt:
        pass
    finally:
        server.shutdown()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
