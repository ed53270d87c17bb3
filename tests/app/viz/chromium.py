"""What the real-browser tests share: their marks, the viewport, waiting, and a page in Debian's chromium."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from app.viz.headless import CHROMIUM, CHROMIUM_ARGS

VIEWPORT = {"width": 1280, "height": 800}

#: a module's ``pytestmark``: marked ``browser``, skipped without Debian's chromium
BROWSER_MARKS = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium (make chromium)"),
]


def wait_for(cond: Callable[[], Any], timeout: float = 30.0, every: float = 0.1, what: str = "condition") -> Any:
    """Poll ``cond`` until it is truthy (returns its value); an AssertionError naming ``what`` after
    ``timeout`` seconds."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = cond()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out waiting for {what}")


@contextlib.contextmanager
def scene_page(
    profile: Path, url: str, *, ready_s: float, on_page: Callable[[Any], None] | None = None
) -> Iterator[Any]:
    """A headless chromium page (its own profile folder) on the scene at ``url``, once its Replan button is
    there (within ``ready_s``); ``on_page`` sees the page before it loads (e.g. to listen to its websocket)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(profile), executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS, viewport=VIEWPORT
        )
        try:
            page = ctx.new_page()
            if on_page is not None:
                on_page(page)
            page.goto(url)
            page.get_by_role("button", name="Replan", exact=True).wait_for(timeout=ready_s * 1e3)
            yield page
        finally:
            ctx.close()
