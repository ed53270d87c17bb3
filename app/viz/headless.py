"""How this project drives a real browser (the browser tests and tools/scene_screenshot.py): Debian's
chromium through Playwright, never a browser Playwright downloads. These flags give WebGL2 through SwiftShader
and keep chromium off the (closed) network (../shared/viser-notes.md)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["CHROMIUM", "CHROMIUM_ARGS"]

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
