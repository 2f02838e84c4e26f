"""A total deadline per VLM call, enforced on the socket: no read, write or connect outlives it.

A timeout in the HTTP stack is per socket operation: a server that sends one byte every 0.5 s never
trips a 2 s read timeout, and one call could take minutes. Here every socket operation's timeout is
clamped to what is left of the current call's deadline (a per-thread value set by
:meth:`CallDeadline.until`), and an operation started after it raises the HTTP stack's own timeout,
which the SDK reports as a timeout like any other.

The clamp sits in the HTTP stack's network backend (``httpcore2.NetworkBackend``, a public interface).
The SDK's HTTP client keeps its connection pools in private attributes; :func:`deadline_http_client`
wraps the backend of each and raises :class:`DeadlineUnsupported` when it finds none, so that a
change in those libraries fails loudly (and the client's tests) rather than lifting the deadline.

Imports: the standard library; ``httpx2``, ``httpcore2`` and ``openai`` lazily.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from typing import Any

__all__ = ["CallDeadline", "DeadlineUnsupported", "deadline_http_client"]

WRITE_CHUNK_BYTES = 64 * 1024
"""Request bodies are written in chunks this big, the deadline checked before each (an image-laden
request is about a megabyte; a server that reads slowly cannot stretch one write past the deadline)."""


class DeadlineUnsupported(RuntimeError):
    """The SDK's HTTP client has no connection pool whose network backend can be wrapped."""


class CallDeadline:
    """The deadline (``time.monotonic()`` seconds) of the call in progress on each thread."""

    def __init__(self) -> None:
        self._local = threading.local()

    @contextlib.contextmanager
    def until(self, deadline: float | None) -> Iterator[None]:
        """Socket operations on this thread end by ``deadline`` (None: no deadline) inside the block."""
        previous = getattr(self._local, "deadline", None)
        self._local.deadline = deadline
        try:
            yield
        finally:
            self._local.deadline = previous

    def remaining(self) -> float | None:
        """Seconds left on this thread's deadline (may be <= 0); None when there is none."""
        deadline = getattr(self._local, "deadline", None)
        return None if deadline is None else deadline - time.monotonic()

    def clamp(self, timeout: float | None, error: type[Exception]) -> float | None:
        """``timeout`` shortened to the time left; ``error`` raised when none is left."""
        remaining = self.remaining()
        if remaining is None:
            return timeout
        if remaining <= 0:
            raise error("the VLM call's deadline has passed")
        return remaining if timeout is None else min(timeout, remaining)


def _deadline_backend(backend: Any, deadline: CallDeadline) -> Any:
    """``backend`` (an ``httpcore2.NetworkBackend``) whose streams keep ``deadline``."""
    import httpcore2

    class DeadlineStream(httpcore2.NetworkStream):
        def __init__(self, stream: Any) -> None:
            self._stream = stream

        def read(self, max_bytes: int, timeout: float | None = None) -> bytes:
            return self._stream.read(max_bytes, deadline.clamp(timeout, httpcore2.ReadTimeout))

        def write(self, buffer: bytes, timeout: float | None = None) -> None:
            view = memoryview(buffer)
            for start in range(0, len(view), WRITE_CHUNK_BYTES):
                self._stream.write(
                    view[start : start + WRITE_CHUNK_BYTES].tobytes(), deadline.clamp(timeout, httpcore2.WriteTimeout)
                )

        def close(self) -> None:
            self._stream.close()

        def start_tls(self, ssl_context: Any, server_hostname: str | None = None, timeout: float | None = None) -> Any:
            tls = self._stream.start_tls(ssl_context, server_hostname, deadline.clamp(timeout, httpcore2.ConnectTimeout))
            return DeadlineStream(tls)

        def get_extra_info(self, info: str) -> Any:
            return self._stream.get_extra_info(info)

    class DeadlineBackend(httpcore2.NetworkBackend):
        def __init__(self) -> None:
            self.wrapped = backend

        def connect_tcp(
            self,
            host: str,
            port: int,
            timeout: float | None = None,
            local_address: str | None = None,
            socket_options: Any = None,
        ) -> Any:
            timeout = deadline.clamp(timeout, httpcore2.ConnectTimeout)
            return DeadlineStream(backend.connect_tcp(host, port, timeout, local_address, socket_options))

        def connect_unix_socket(self, path: str, timeout: float | None = None, socket_options: Any = None) -> Any:
            timeout = deadline.clamp(timeout, httpcore2.ConnectTimeout)
            return DeadlineStream(backend.connect_unix_socket(path, timeout, socket_options))

        def sleep(self, seconds: float) -> None:
            backend.sleep(seconds)

    return DeadlineBackend()


def deadline_http_client(deadline: CallDeadline, timeout: float) -> Any:
    """The SDK's default HTTP client (its limits, redirects, proxies from the environment) whose
    every connection keeps ``deadline``; ``timeout`` is the per-operation timeout."""
    import openai

    client = openai.DefaultHttpxClient(timeout=timeout)
    # httpx2.Client: the default transport and one per proxy mount, each an HTTPTransport over an
    # httpcore2 pool that makes its connections with ``_network_backend``.
    transports = [client._transport, *client._mounts.values()]
    wrapped = 0
    for transport in transports:
        pool = getattr(transport, "_pool", None)
        if pool is not None and hasattr(pool, "_network_backend"):
            pool._network_backend = _deadline_backend(pool._network_backend, deadline)
            wrapped += 1
    if wrapped == 0:
        client.close()
        raise DeadlineUnsupported(
            "the openai SDK's HTTP client keeps no connection pool this version of imaginenav knows how to "
            "bound; the VLM call deadline cannot be enforced (pin the httpx2/httpcore2 versions it was tested with)"
        )
    return client
