"""A scripted OpenAI-compatible chat-completions server on 127.0.0.1: tests, and offline end-to-end runs.

A real HTTP server (stdlib ``http.server``, one thread per request) that answers
``POST /v1/chat/completions`` with the next entry of a script and records every request, so the
``VLMClient`` (and the VLM planner and detector over it) run unchanged against it, no key, no network::

    from imaginenav.planners.vlm import VLMPlanner, VLMPlannerConfig
    from imaginenav.vlm.client import VLMConfig
    from imaginenav.vlm.testing import Reply, ScriptedChatServer

    script = ['{"Reason": "a door", "Choice": 2}', 429, Reply("late", delay_s=2.0)]
    with ScriptedChatServer(replies=script, when_exhausted='{"Reason": "scripted", "Choice": 1}') as server:
        planner = VLMPlanner(VLMPlannerConfig(vlm=VLMConfig(base_url=server.url, model="scripted")))
        ...  # run the agent; every later call gets the when_exhausted reply
        server.requests  # the JSON bodies received, in order

A script entry is one of:

- ``str``: a 200 reply whose assistant message is that text;
- ``int``: that HTTP status (429, 500, ...) with an OpenAI-style error body;
- ``Reply``: full control (status, error message, delay before answering, headers such as
  ``Retry-After``, token usage, or a verbatim body);
- a callable taking the request's JSON body and returning one of the above (to answer from the prompt).

When the script runs out the server answers ``when_exhausted`` (default: HTTP 500 "script exhausted").

Misbehaving servers, for the client's time and secret guarantees (each a ``Reply`` field; the module
constants are ready-made entries, e.g. ``ScriptedChatServer(when_exhausted=HANG)``):

- ``HANG`` (``hang=True``): accept the request and never answer (until the server closes);
- ``Reply(..., trickle_s=0.5)``: send the whole response, status line first, one byte every 0.5 s;
- ``DROP`` (``drop=True``): close the connection without a response;
- ``Reply(text="... $api_key ...", echo_key=True)``: echo the bearer token the client sent;
- ``int`` entries such as ``503``: the 5xx mode;
- :func:`refused_url`: a base URL on which nothing listens (connections are refused).

``GET /v1/models`` (what ``VLMClient.probe`` asks) answers ``models_reply`` (default: a one-model
list) without touching the script; those requests are kept in ``model_list_requests``.

From a shell, for ``imaginenav run --planner vlm --vlm-base-url ...`` in another terminal::

    python -m imaginenav.vlm.testing --port 8000 --reply '{"Reason": "scripted", "Choice": 1}'

``message_texts``, ``image_urls`` and ``decode_data_url`` read back what a request sent.
"""

from __future__ import annotations

import argparse
import base64
import dataclasses
import http.server
import io
import json
import logging
import socket
import threading
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "Reply",
    "ReceivedRequest",
    "ScriptedChatServer",
    "ScriptEntry",
    "HANG",
    "DROP",
    "refused_url",
    "message_texts",
    "image_urls",
    "decode_data_url",
    "main",
]

logger = logging.getLogger(__name__)

DEFAULT_USAGE = {"prompt_tokens": 1000, "completion_tokens": 50, "total_tokens": 1050}
"""Token usage a 200 reply reports unless its ``Reply`` says otherwise."""


@dataclass
class Reply:
    """One scripted answer of the server."""

    text: str = ""
    """The assistant message's content (of a 200 reply)."""
    status: int = 200
    """HTTP status; not 200: an error reply with ``error`` as its message."""
    error: str = "error"
    """The message of an error reply's ``{"error": {"message": ...}}`` body."""
    delay_s: float = 0.0
    """Wait this long before answering, seconds (a client timeout); closing the server cuts it short."""
    headers: Mapping[str, str] = field(default_factory=dict)
    """Extra response headers, e.g. ``{"Retry-After": "0.5"}``."""
    usage: Mapping[str, int] | None = None
    """The reply's token usage; None: ``DEFAULT_USAGE``."""
    body: str | None = None
    """Send this verbatim as the response body instead (malformed or unusual replies), with ``status``."""
    hang: bool = False
    """Never answer (the request waits until the server closes): a server that is up but stuck."""
    trickle_s: float | None = None
    """Send the response one byte every this many seconds (status line, headers and body)."""
    drop: bool = False
    """Close the connection without any response."""
    echo_key: bool = False
    """Replace ``$api_key`` in ``text``, ``error`` and ``body`` by the bearer token the request sent."""


HANG = Reply(hang=True)
"""A request that is never answered."""
DROP = Reply(drop=True)
"""A connection closed without a response."""


ScriptEntry = str | int | Reply | Callable[[dict], str | int | Reply]
"""A reply text, an HTTP error status, a ``Reply``, or a callable from the request body to one of these."""


@dataclass
class ReceivedRequest:
    """A request the server received."""

    path: str
    """The request path, e.g. ``/v1/chat/completions``."""
    headers: dict[str, str]
    """Its headers, names lower-cased."""
    body: dict
    """Its JSON body."""


def _checked(entry: Any) -> ScriptEntry:
    """The entry, if it is one a script can hold (a clear error now rather than in the server thread)."""
    if not callable(entry):
        _as_reply(entry)
    return entry


def _as_reply(entry: Any) -> Reply:
    if isinstance(entry, Reply):
        return entry
    if isinstance(entry, bool) or not isinstance(entry, (str, int)):
        raise TypeError(f"a script entry is a str, an int status, a Reply or a callable, not {type(entry).__name__}")
    if isinstance(entry, int):
        return Reply(status=entry, error=f"scripted HTTP {entry}")
    return Reply(text=entry)


class ScriptedChatServer:
    """An OpenAI-compatible chat-completions server on 127.0.0.1 answering from a script (see the module
    docstring). A context manager; or call ``start()`` and ``close()``."""

    def __init__(
        self,
        replies: Iterable[ScriptEntry] = (),
        *,
        when_exhausted: ScriptEntry | None = None,
        port: int = 0,
    ) -> None:
        """``replies``: the script, answered in order; ``when_exhausted``: the answer once it is spent
        (None: HTTP 500 "script exhausted"); ``port``: 0 picks a free one."""
        self.script: list[ScriptEntry] = [_checked(entry) for entry in replies]
        """Entries not answered yet (append to it, or use ``add``/``reply``/``fail``)."""
        self.when_exhausted = None if when_exhausted is None else _checked(when_exhausted)
        self.received: list[ReceivedRequest] = []
        """Every chat-completions request (every POST) received, in order."""
        self.models_reply: Reply | None = None
        """The answer to ``GET /v1/models``; None: a list naming the model "scripted"."""
        self.model_list_requests: list[ReceivedRequest] = []
        """Every ``GET`` received (model-list probes), in order."""
        self._port = port
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._httpd: http.server.ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    # -- script --------------------------------------------------------------------------------------

    def add(self, *entries: ScriptEntry) -> ScriptedChatServer:
        """Append entries to the script; returns the server (calls chain)."""
        checked = [_checked(entry) for entry in entries]
        with self._lock:
            self.script.extend(checked)
        return self

    def reply(self, text: str, **fields: Any) -> ScriptedChatServer:
        """Append a 200 reply; ``fields`` are ``Reply``'s (``delay_s``, ``usage``, ``headers``)."""
        return self.add(Reply(text=text, **fields))

    def fail(self, status: int, error: str = "error", **fields: Any) -> ScriptedChatServer:
        """Append an error reply with HTTP ``status`` and message ``error``; ``fields`` are ``Reply``'s."""
        return self.add(Reply(status=status, error=error, **fields))

    @property
    def requests(self) -> list[dict]:
        """The JSON bodies of the requests received, in order."""
        with self._lock:
            return [request.body for request in self.received]

    # -- serving -------------------------------------------------------------------------------------

    @property
    def url(self) -> str:
        """Base URL for ``VLMConfig.base_url``, ending in ``/v1``."""
        if self._httpd is None:
            raise RuntimeError("ScriptedChatServer is not started: use it as a context manager or call start()")
        return f"http://127.0.0.1:{self._httpd.server_address[1]}/v1"

    def start(self) -> ScriptedChatServer:
        """Listen on 127.0.0.1 (in a daemon thread)."""
        if self._httpd is not None:
            return self
        self._stop.clear()
        self._httpd = http.server.ThreadingHTTPServer(("127.0.0.1", self._port), self._handler_class())
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
        self._thread.start()
        logger.debug("scripted chat server at %s", self.url)
        return self

    def close(self) -> None:
        """Stop serving (delayed answers in progress are cut short)."""
        if self._httpd is None:
            return
        self._stop.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        self._httpd = None

    def __enter__(self) -> ScriptedChatServer:
        return self.start()

    def __exit__(self, *exc_info: Any) -> None:
        self.close()

    def _next_reply(self, body: dict) -> Reply:
        with self._lock:
            entry = self.script.pop(0) if self.script else self.when_exhausted
        if entry is None:
            return Reply(status=500, error="script exhausted")
        if not callable(entry):
            return _as_reply(entry)
        try:
            return _as_reply(entry(body))
        except Exception as error:  # A bad script function: answer 500 and say why, do not kill the thread.
            logger.warning("scripted chat server: the script function failed: %s", error)
            return Reply(status=500, error=f"script function failed: {error}")

    def _answer(self, path: str, headers: dict[str, str], raw_body: bytes) -> tuple[Reply, bytes]:
        """Record a request and make its reply and response body (the reply says how to send it)."""
        body = json.loads(raw_body or b"{}")
        with self._lock:
            self.received.append(ReceivedRequest(path=path, headers=headers, body=body))
        reply = self._next_reply(body)
        if reply.delay_s:
            self._stop.wait(reply.delay_s)
        if reply.hang:
            self._stop.wait()
        if path != "/v1/chat/completions":
            reply = Reply(status=404, error=f"no route {path}")
        if reply.echo_key:
            reply = _with_key(reply, headers)
        if reply.body is not None:
            payload = reply.body
        elif reply.status == 200:
            payload = json.dumps(
                {
                    "id": "chatcmpl-scripted",
                    "object": "chat.completion",
                    "created": 0,
                    "model": body.get("model", ""),
                    "choices": [{"index": 0, "message": {"role": "assistant", "content": reply.text}, "finish_reason": "stop"}],
                    "usage": dict(DEFAULT_USAGE if reply.usage is None else reply.usage),
                }
            )
        else:
            payload = json.dumps({"error": {"message": reply.error, "type": "scripted"}})
        return reply, payload.encode()

    def _answer_get(self, path: str, headers: dict[str, str]) -> tuple[Reply, bytes]:
        """The answer to a GET (``/v1/models``: ``models_reply``), recorded."""
        with self._lock:
            self.model_list_requests.append(ReceivedRequest(path=path, headers=headers, body={}))
            reply = self.models_reply
        if path != "/v1/models":
            reply = Reply(status=404, error=f"no route {path}")
        if reply is None:
            return Reply(), json.dumps(
                {"object": "list", "data": [{"id": "scripted", "object": "model", "owned_by": "test"}]}
            ).encode()
        if reply.delay_s:
            self._stop.wait(reply.delay_s)
        if reply.hang:
            self._stop.wait()
        if reply.echo_key:
            reply = _with_key(reply, headers)
        if reply.body is not None:
            return reply, reply.body.encode()
        if reply.status == 200:
            return reply, json.dumps({"object": "list", "data": []}).encode()
        return reply, json.dumps({"error": {"message": reply.error, "type": "scripted"}}).encode()

    def _handler_class(self) -> type[http.server.BaseHTTPRequestHandler]:
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: Any) -> None:  # To logging, not stderr.
                logger.debug("scripted chat server: " + format, *args)

            def do_POST(self) -> None:
                raw_body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
                headers = {k.lower(): v for k, v in self.headers.items()}
                self._send(*server._answer(self.path, headers, raw_body))

            def do_GET(self) -> None:
                headers = {k.lower(): v for k, v in self.headers.items()}
                self._send(*server._answer_get(self.path, headers))

            def _send(self, reply: Reply, payload: bytes) -> None:
                if reply.drop or (reply.hang and server._stop.is_set()):
                    self.close_connection = True  # No response at all.
                    return
                try:
                    if reply.trickle_s is not None:
                        self._trickle(reply, payload)
                        return
                    self.send_response(reply.status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(payload)))
                    for name, value in reply.headers.items():
                        self.send_header(name, value)
                    self.end_headers()
                    self.wfile.write(payload)
                except (BrokenPipeError, ConnectionResetError):  # The client gave up (it timed out).
                    self.close_connection = True

            def _trickle(self, reply: Reply, payload: bytes) -> None:
                lines = [f"HTTP/1.1 {reply.status} scripted", "Content-Type: application/json", f"Content-Length: {len(payload)}"]
                lines += [f"{name}: {value}" for name, value in reply.headers.items()]
                raw = ("\r\n".join(lines) + "\r\n\r\n").encode() + payload
                self.close_connection = True
                for index in range(len(raw)):
                    if index and server._stop.wait(reply.trickle_s):
                        return  # The server is closing.
                    self.wfile.write(raw[index : index + 1])
                    self.wfile.flush()

        return Handler


def _with_key(reply: Reply, headers: Mapping[str, str]) -> Reply:
    """``reply`` with ``$api_key`` replaced by the request's bearer token."""
    token = headers.get("authorization", "").removeprefix("Bearer ").strip()
    return dataclasses.replace(
        reply,
        text=reply.text.replace("$api_key", token),
        error=reply.error.replace("$api_key", token),
        body=None if reply.body is None else reply.body.replace("$api_key", token),
        echo_key=False,
    )


def refused_url() -> str:
    """A ``/v1`` base URL on 127.0.0.1 where nothing listens (a port just freed): connections are refused."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"http://127.0.0.1:{port}/v1"


# -- reading back what a request sent ------------------------------------------------------------------


def message_texts(body: Mapping[str, Any]) -> list[str]:
    """Every text part of every message of a chat-completions request body, in order."""
    texts = []
    for message in body["messages"]:
        content = message["content"]
        if isinstance(content, str):
            texts.append(content)
        else:
            texts.extend(part["text"] for part in content if part["type"] == "text")
    return texts


def image_urls(body: Mapping[str, Any]) -> list[str]:
    """Every image URL (data URLs, as the client sends them) of a chat-completions request body."""
    return [
        part["image_url"]["url"]
        for message in body["messages"]
        if not isinstance(message["content"], str)
        for part in message["content"]
        if part["type"] == "image_url"
    ]


def decode_data_url(url: str):
    """The PIL image of a ``data:image/...;base64,`` URL."""
    from PIL import Image

    header, _, data = url.partition(",")
    if not (header.startswith("data:image/") and header.endswith(";base64")):
        raise ValueError(f"not a base64 image data URL: {header[:40]!r}")
    return Image.open(io.BytesIO(base64.b64decode(data)))


def main(argv: list[str] | None = None) -> None:
    """Serve one reply to every request until interrupted (for offline runs of the agent)."""
    parser = argparse.ArgumentParser(
        prog="python -m imaginenav.vlm.testing",
        description="A scripted OpenAI-compatible chat-completions server on 127.0.0.1 that answers every request alike.",
    )
    parser.add_argument("--port", type=int, default=8000, help="port on 127.0.0.1 (0: any free one)")
    parser.add_argument("--reply", default='{"Reason": "scripted reply", "Choice": 1}', help="the assistant text of every reply")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        server = ScriptedChatServer(when_exhausted=args.reply, port=args.port).start()
    except OSError as error:
        raise SystemExit(f"cannot listen on 127.0.0.1:{args.port}: {error.strerror}") from None
    logger.info("scripted chat server at %s (Ctrl-C stops it)", server.url)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()


if __name__ == "__main__":
    main()
