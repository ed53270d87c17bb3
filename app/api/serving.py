"""Serving the REST app with uvicorn: the listening socket ``fleetplan serve`` uses, and the same server in a
background thread (for tests and benchmarks that talk HTTP to a live server)."""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

__all__ = ["listen_socket", "serve_in_thread"]


def listen_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket for uvicorn (``port`` 0 picks a free one). Made with ``IPPROTO_TCP`` so that
    asyncio sets ``TCP_NODELAY`` on its connections (``socket.create_server``'s protocol 0 does not, and every
    keep-alive response then waits ~40 ms for a delayed ACK)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(2048)
    except OSError:
        sock.close()
        raise
    return sock


@contextlib.contextmanager
def serve_in_thread(app: Any, *, startup_timeout_s: float = 30.0) -> Iterator[str]:
    """``app`` served by uvicorn in a daemon thread on 127.0.0.1 (a free port); yields the base URL."""
    import uvicorn

    sock = listen_socket("127.0.0.1", 0)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="on"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    t0 = time.monotonic()
    try:
        while not server.started:
            if not thread.is_alive() or time.monotonic() - t0 > startup_timeout_s:
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.01)
        yield f"http://127.0.0.1:{sock.getsockname()[1]}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        sock.close()
