"""The request body cap, as ASGI middleware: a body over ``max_body_bytes`` is a ``413`` before it is read.

A declared ``Content-Length`` over the cap is refused at once, without reading a byte of the body; a body
without one (chunked) is counted as it streams in and refused as soon as it passes the cap, so the server never
holds more than the cap (plus one chunk) of any request, whatever the client sends. Bodies under the cap are
then parsed by FastAPI as usual; the text, map and robot limits are checked next (``app/api/models.py``,
``app/api/convert.py``), all before the scenario is built.
"""

from __future__ import annotations

from typing import Any

from .errors import send_detail

__all__ = ["BodyLimit"]

Scope = dict[str, Any]
Message = dict[str, Any]


class BodyLimit:
    """Refuse HTTP request bodies over ``max_bytes`` with ``413`` (``{"detail": ...}``, ``Connection: close``)."""

    def __init__(self, app: Any, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = _content_length(scope)
        if declared is not None and declared > self.max_bytes:
            await self._refuse(send)
            return
        received = 0
        refused = False
        started = False

        async def counted_receive() -> Message:
            nonlocal received, refused
            if refused:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    refused = True
                    if not started:
                        await self._refuse(send)
                    return {"type": "http.disconnect"}  # the app stops reading; what it answers is dropped
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if refused:
                return
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        await self.app(scope, counted_receive, guarded_send)

    async def _refuse(self, send: Any) -> None:
        why = f"the request body is larger than {self.max_bytes} bytes (the server's max_body_bytes)"
        await send_detail(send, 413, why, ((b"connection", b"close"),))


def _content_length(scope: Scope) -> int | None:
    for name, value in scope.get("headers", ()):
        if name == b"content-length":
            try:
                return int(value)
            except ValueError:
                return None  # the server (h11/httptools) refuses a malformed length itself
    return None
