"""Request bodies, as ASGI middleware: each one capped, and all of them at once bounded too.

- **The cap.** A body over ``max_body_bytes`` is a ``413`` before it is read: a declared ``Content-Length`` over
  the cap is refused at once, without reading a byte of the body; a body without one (chunked) is counted as it
  streams in and refused as soon as it passes the cap, so the server never holds more than the cap (plus one
  chunk) of any request, whatever the client sends.
- **The budget.** Parsing multiplies a body's size (a 4 MiB JSON of a million empty lists becomes ~170 MB of
  Python objects, and a copy or two on the way to the scenario), so bodies are admitted only while their sizes
  fit ``max_inflight_body_bytes`` together (a chunked body counts as the cap); a request that does not fit waits
  its turn, first come first served, for at most :data:`BUDGET_WAIT_S`, then gets a ``429`` with
  ``Retry-After`` (as a full queue does). A body's bytes come back when its request has been answered.
  Requests without a body (polls, health) never wait.

Bodies that are admitted are then parsed by FastAPI as usual; the text, map and robot limits are checked next
(``app/api/models.py``, ``app/api/convert.py``), all before the scenario is built.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
from typing import Any

from .errors import send_detail

__all__ = ["BUDGET_WAIT_S", "BodyBudget", "BodyLimit"]

Scope = dict[str, Any]
Message = dict[str, Any]

BUDGET_WAIT_S = 10.0  # how long a request waits for room in the body budget before its 429


class BodyBudget:
    """Bytes of request bodies admitted at once (``total``), handed out first come first served.

    Used from one event loop (the server's); :meth:`acquire` waits, :meth:`release` gives bytes back."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.free = total
        self._waiting: collections.deque[tuple[int, asyncio.Future[None]]] = collections.deque()

    async def acquire(self, n: int, timeout: float) -> bool:
        """Take ``n`` bytes (at most ``total``), waiting up to ``timeout`` seconds; False if they never fit."""
        n = min(n, self.total)
        if not self._waiting and n <= self.free:
            self.free -= n
            return True
        turn = asyncio.get_running_loop().create_future()
        entry = (n, turn)
        self._waiting.append(entry)
        try:
            await asyncio.wait_for(asyncio.shield(turn), timeout)
            return True
        except TimeoutError:
            if turn.done():  # admitted at the last moment: keep it
                return True
            self._leave(entry)
            return False
        except BaseException:  # cancelled while waiting (the server stops): give back, or leave the line
            if turn.done():
                self.release(n)
            else:
                self._leave(entry)
            raise

    def _leave(self, entry: tuple[int, asyncio.Future[None]]) -> None:
        self._waiting.remove(entry)
        self._admit()  # those behind it may fit now

    def release(self, n: int) -> None:
        self.free += min(n, self.total)
        self._admit()

    def _admit(self) -> None:
        while self._waiting and self._waiting[0][0] <= self.free:
            n, turn = self._waiting.popleft()
            self.free -= n
            turn.set_result(None)


class BodyLimit:
    """The cap (``413``, ``Connection: close``) and the budget (``429``, ``Retry-After``); see the module
    docstring. ``budget_bytes`` below ``max_bytes`` is raised to it (every allowed body must be able to fit)."""

    def __init__(self, app: Any, max_bytes: int, budget_bytes: int | None = None, retry_after_s: int = 2) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.budget = BodyBudget(max(budget_bytes or max_bytes, max_bytes))
        self.retry_after_s = retry_after_s

    async def __call__(self, scope: Scope, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = _content_length(scope)
        if declared is not None and declared > self.max_bytes:
            await self._refuse(send)
            return
        need = declared if declared is not None else self.max_bytes if _chunked(scope) else 0
        if need == 0:
            await self.app(scope, receive, send)
            return
        if not await self.budget.acquire(need, BUDGET_WAIT_S):
            why = "too many request bodies are being read at once (the server's max_inflight_body_bytes); try again"
            await send_detail(send, 429, why, ((b"retry-after", str(self.retry_after_s).encode()),))
            return
        try:
            await self._capped(scope, receive, send)
        finally:
            self.budget.release(need)

    async def _capped(self, scope: Scope, receive: Any, send: Any) -> None:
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
            with contextlib.suppress(ValueError):  # the server (h11/httptools) refuses a malformed length itself
                return max(int(value), 0)
            return None
    return None


def _chunked(scope: Scope) -> bool:
    return any(name == b"transfer-encoding" and b"chunked" in value.lower() for name, value in scope.get("headers", ()))
