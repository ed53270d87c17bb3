"""The API token: its check, shared by the REST API (``app/api/security.py``) and the scene (``app/viz/guard.py``),
and its redaction from every log line (``fleetplan serve --debug`` logs request lines, websocket handshakes
and their headers)."""

from __future__ import annotations

import hmac
import logging
import re
from typing import Any

__all__ = ["REDACTED", "TokenRedaction", "install_token_redaction", "redact", "token_matches"]

REDACTED = "[redacted]"
# a token in a query (?token=, &token=), the scene's cookie, and an Authorization header's credentials
_SECRETS = (
    re.compile(r"(?i)([?&;]token=)[^&\s\"'#]+"),
    re.compile(r"(?i)(fleetplan_token=)[^;\s\"',]+"),
    re.compile(r"(?i)(\bbearer\s+)[^\s\"',]+"),
)


def token_matches(given: str | None, expected: str) -> bool:
    """Whether ``given`` is the token; the comparison takes the same time whatever the guess."""
    return given is not None and hmac.compare_digest(given.encode("utf-8", "replace"), expected.encode("utf-8"))


def redact(text: str, token: str | None = None) -> str:
    """``text`` with every token-like secret replaced by :data:`REDACTED` (right or wrong: a wrong guess is
    somebody's secret too), and ``token`` itself wherever it appears."""
    if token:
        text = text.replace(token, REDACTED)
    for pattern in _SECRETS:
        text = pattern.sub(lambda m: m.group(1) + REDACTED, text)
    return text


class TokenRedaction(logging.Filter):
    """Redacts secrets (see :func:`redact`) from a record's message and its string arguments, so that every
    formatter (uvicorn's access formatter reads the arguments) writes them redacted."""

    def __init__(self, token: str | None = None) -> None:
        super().__init__()
        self.token = token

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.msg, str):
            record.msg = redact(record.msg, self.token)
        if isinstance(record.args, tuple):
            record.args = tuple(self._clean(a) for a in record.args)
        elif isinstance(record.args, dict):
            record.args = {k: self._clean(v) for k, v in record.args.items()}
        return True

    def _clean(self, value: Any) -> Any:
        return redact(value, self.token) if isinstance(value, str) else value


def install_token_redaction(token: str | None = None) -> TokenRedaction:
    """Put a :class:`TokenRedaction` on every handler there is now (the root's, uvicorn's own; call it after
    uvicorn configured its logging): a filter on a handler sees the records of every logger writing to it."""
    redaction = TokenRedaction(token)
    handlers = list(logging.getLogger().handlers)
    for logger in list(logging.Logger.manager.loggerDict.values()):
        if isinstance(logger, logging.Logger):
            handlers.extend(logger.handlers)
    for handler in dict.fromkeys(handlers):
        if not any(isinstance(f, TokenRedaction) for f in handler.filters):
            handler.addFilter(redaction)
    return redaction
