"""``/docs`` (Swagger UI) and ``/redoc`` render in a real browser with no network but the server's: their files
come from this server, not a CDN. Playwright drives Debian's /usr/bin/chromium headless; every request to
another host is aborted, and counted. Screenshots go to ``tmp_path`` (``FLEETPLAN_SCREENSHOTS=dir`` keeps them).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from app.api import create_app
from app.viz.headless import CHROMIUM, CHROMIUM_ARGS

from .conftest import live_server

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium (make chromium)"),
]


def test_swagger_ui_and_redoc_render_offline(settings, service, tmp_path):
    from playwright.sync_api import sync_playwright

    shots = Path(os.environ.get("FLEETPLAN_SCREENSHOTS") or tmp_path)
    shots.mkdir(parents=True, exist_ok=True)
    with live_server(create_app(settings, service=service)) as url, sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path / "chromium"),
            executable_path=str(CHROMIUM),
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 800},
        )
        foreign: list[str] = []

        def only_this_server(route):
            if route.request.url.startswith(url):
                route.continue_()
            else:
                foreign.append(route.request.url)
                route.abort()

        ctx.route("**/*", only_this_server)
        page = ctx.new_page()
        page.goto(f"{url}/docs")
        page.locator(".opblock").first.wait_for(timeout=30_000)
        assert page.locator(".opblock").count() >= 15  # every operation is listed
        page.screenshot(path=str(shots / "docs-swagger.png"))
        page.goto(f"{url}/redoc")
        page.locator("h2", has_text="Queue a planning job").first.wait_for(timeout=30_000)
        page.screenshot(path=str(shots / "docs-redoc.png"))
        ctx.close()
    assert foreign == []
