"""Screenshot of the 3D scene in headless Chromium (for the README's docs/screenshot.png).

Starts a planning service and the scene on a free port, waits for the plan, moves the clock to ``--time``
(paused there), opens Debian's /usr/bin/chromium through Playwright, waits for the software renderer, closes
the "software WebGL" notice and saves the page::

    python tools/scene_screenshot.py --scenario crossing --time 6 --out docs/screenshot.png
    python tools/scene_screenshot.py --scenario arena --obstacle 9,5 --edit-at 2 --time 5.5
    python tools/scene_screenshot.py --all docs/scenarios --time-share 0.4   # every shipped scenario, small PNGs
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from app.service import PlanningService
from app.settings import Settings
from app.viz import start_scene
from app.viz.headless import CHROMIUM, CHROMIUM_ARGS


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="crossing", help="shipped name, saved id or scenario JSON file")
    ap.add_argument("--method", help="planning method (default: the scenario's if registered, else the first)")
    ap.add_argument("--time", type=float, help="pause the animation at this time (s); default: let it play")
    ap.add_argument("--obstacle", action="append", default=[], metavar="ROW,COL", help="add an obstacle (repeatable)")
    ap.add_argument("--edit-at", type=float, default=0.0, help="time (s) at which the obstacles are added")
    ap.add_argument("--out", default="docs/screenshot.png")
    ap.add_argument("--width", type=int, default=1400)
    ap.add_argument("--height", type=int, default=860)
    ap.add_argument("--wait", type=float, default=10.0, help="seconds to let the software renderer draw")
    ap.add_argument("--all", metavar="DIR", help="one small PNG per shipped scenario into DIR (one scene, reloaded)")
    ap.add_argument("--names", help="with --all: only these shipped scenarios (comma-separated)")
    ap.add_argument("--time-share", type=float, default=0.4, help="with --all: pause at this share of the run")
    ap.add_argument("--thumb-width", type=int, default=900, help="with --all: width of the PNGs")
    args = ap.parse_args()
    if args.all:
        return shoot_all(args)

    tmp = Path(tempfile.mkdtemp())
    settings = Settings(viz_port=0, workers=1, default_scenario=args.scenario, db_path=tmp / "s.sqlite3")
    with PlanningService(settings) as service:
        handle = start_scene(service, settings)
        try:
            if args.method:
                handle.session.set_method(args.method)
                handle.session.replan()
            handle.session.wait_idle(60)
            if args.obstacle:
                handle.session.play(False)
                handle.session.seek(args.edit_at)
                for spec in args.obstacle:
                    row, col = (int(v) for v in spec.split(","))
                    handle.session.toggle_obstacle((row, col))
                    handle.session.wait_idle(60)
                handle.session.play(True)
            if args.time is not None:
                handle.session.play(False)
                handle.session.seek(args.time)
            with sync_playwright() as p:
                ctx = p.chromium.launch_persistent_context(
                    str(tmp / "chromium"),
                    executable_path=str(CHROMIUM),
                    headless=True,
                    args=CHROMIUM_ARGS,
                    viewport={"width": args.width, "height": args.height},
                )
                page = ctx.new_page()
                page.goto(handle.url)
                page.get_by_role("button", name="Replan", exact=True).wait_for(timeout=30_000)
                time.sleep(2)
                for button in page.locator(".mantine-Notification-root button").all():
                    button.click()  # the "software WebGL rendering" notice
                time.sleep(args.wait)
                Path(args.out).parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=args.out)
                ctx.close()
            state = handle.session.state()
            result = state.timeline.current.result
            print(f"{args.out}: scenario {state.scenario.name}, {result.method if result else '-'}: {state.status}")
        finally:
            handle.close()
    return 0


def shoot_all(args: argparse.Namespace) -> int:
    """Every shipped scenario in turn in one scene and one page: planned, paused at ``--time-share`` of its
    run, screenshotted and scaled down to ``--thumb-width``."""
    from PIL import Image

    from app.catalog import MapCatalog, catalog_dirs

    out = Path(args.all)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp())
    names = MapCatalog(catalog_dirs()).scenario_names()
    if args.names:
        names = [n for n in names if n in args.names.split(",")]
    settings = Settings(viz_port=0, workers=1, default_scenario=names[0], db_path=tmp / "s.sqlite3")
    with PlanningService(settings) as service, sync_playwright() as p:
        handle = start_scene(service, settings)
        try:
            ctx = p.chromium.launch_persistent_context(
                str(tmp / "chromium"),
                executable_path=str(CHROMIUM),
                headless=True,
                args=CHROMIUM_ARGS,
                viewport={"width": args.width, "height": args.height},
            )
            page = ctx.new_page()
            page.goto(handle.url)
            page.get_by_role("button", name="Replan", exact=True).wait_for(timeout=60_000)
            _close_notices(page, wait_s=20.0)  # the "software WebGL" notice comes a few seconds after the panel
            for name in names:
                handle.session.load(handle.view.panels.library.resolve(name))
                handle.session.wait_idle(120)
                deadline = time.monotonic() + 120
                while handle.session.state().timeline.current.result is None and time.monotonic() < deadline:
                    time.sleep(0.2)  # the load command may not have started when wait_idle looked
                state = handle.session.state()
                handle.session.play(False)
                handle.session.seek(args.time_share * state.timeline.end)
                time.sleep(2)
                _close_notices(page, wait_s=0.0)
                time.sleep(args.wait)
                shot = tmp / f"{name}.png"
                page.screenshot(path=str(shot), timeout=120_000)
                img = Image.open(shot).convert("RGB")
                h = round(img.height * args.thumb_width / img.width)
                img.resize((args.thumb_width, h), Image.LANCZOS).save(out / f"{name}.png", optimize=True)
                result = handle.session.state().timeline.current.result
                print(f"{out / name}.png: {result.method if result else '-'}: {handle.session.state().status}")
            ctx.close()
        finally:
            handle.close()
    return 0


def _close_notices(page, *, wait_s: float) -> None:
    """Close the page's notifications (viser's "software WebGL rendering" notice), waiting up to ``wait_s`` for
    the first one to show."""
    notices = page.locator(".mantine-Notification-root")
    if wait_s > 0:
        with contextlib.suppress(Exception):
            notices.first.wait_for(timeout=wait_s * 1000)
    for button in notices.locator("button").all():
        with contextlib.suppress(Exception):
            button.click(timeout=2_000)
    with contextlib.suppress(Exception):
        notices.first.wait_for(state="detached", timeout=5_000)


if __name__ == "__main__":
    sys.exit(main())
