"""The API token check, shared by the REST API (``app/api/security.py``) and the scene (``app/viz/guard.py``)."""

from __future__ import annotations

import hmac

__all__ = ["token_matches"]


def token_matches(given: str | None, expected: str) -> bool:
    """Whether ``given`` is the token; the comparison takes the same time whatever the guess."""
    return given is not None and hmac.compare_digest(given.encode("utf-8", "replace"), expected.encode("utf-8"))
