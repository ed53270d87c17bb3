"""The scene in a real browser: Playwright drives Debian's /usr/bin/chromium (headless, SwiftShader WebGL).

One page for the module (rendering is slow in software): it loads and renders the map, paths, robots and
panels; clicking Replan produces a new plan; dragging a goal's gizmo arrow changes that robot's path; a click
in add-obstacle mode adds an obstacle that the new paths avoid. Screenshots are written to ``tmp_path`` (set
``FLEETPLAN_SCREENSHOTS=dir`` to keep them).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.settings import Settings
from app.viz import start_scene
from app.viz.geometry import PALETTE
from tests.planner.helpers import scenario

from .chromium import BROWSER_MARKS, VIEWPORT, scene_page, wait_for

PAGE_LOAD_S = 90.0  # a page's GUI to appear (software WebGL on a shared, loaded machine)
UPDATE_S = 30.0  # a panel change to reach a page

pytestmark = BROWSER_MARKS


@pytest.fixture(scope="module")
def scene(service, tmp_path_factory):
    """Two robots on parallel lanes, planned by ``auto`` (the coordination planner)."""
    lanes = scenario(["." * 12] * 7, [("a", (0, 1), (11, 1)), ("b", (0, 5), (11, 5))], name="lanes", method="auto")
    settings = Settings(viz_port=0, db_path=tmp_path_factory.mktemp("db") / "s.sqlite3")
    handle = start_scene(service, settings, scenario=lanes)
    handle.session.play(False)  # robots at their starts: the clicks below aim at fixed places
    assert handle.session.wait_idle(30)
    yield handle
    handle.close()


@pytest.fixture(scope="module")
def page(scene):
    profile = Path(scene.session.service.settings.db_path).parent / "chromium"
    with scene_page(profile, scene.url, ready_s=PAGE_LOAD_S) as pg:
        yield pg


def _client(scene):
    clients = wait_for(lambda: list(scene.server.get_clients().values()), what="a browser client")
    client = clients[0]
    wait_for(lambda: client.camera.update_timestamp > 0, what="the client's camera")
    return client


def _look_down(scene, client, centre, height):
    """Put the camera above ``centre`` (x, y) looking almost straight down (+y up on screen), and wait until the
    browser reports that camera back, steady (its controls may animate the move)."""
    c = np.array([centre[0], centre[1], 0.0])
    target = c + np.array([0.0, -0.02 * height, height])
    cam = client.camera
    t_set = time.time()
    cam.position = target
    cam.look_at = c
    seen: list[np.ndarray] = []

    def steady():
        if cam.update_timestamp <= t_set + 1e-3:
            return False  # no report from the browser since the move
        seen.append(np.array(cam.position, dtype=float))
        return len(seen) >= 3 and np.allclose(seen[-1], target, atol=1e-2) and np.allclose(seen[-1], seen[-3])

    wait_for(steady, every=0.25, what="the browser's camera to settle")
    time.sleep(1.0)  # a couple of software-rendered frames


def _pixel(page, client, xyz):
    """Project a world point to page pixels with the client's own camera (OpenCV convention, as viser).

    The camera reports its render size, which viser lowers when frames are slow; the projection is done in
    normalised coordinates and scaled to the canvas element's size on the page."""
    cam = client.camera
    w, x, y, z = cam.wxyz
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    pc = r.T @ (np.asarray(xyz, dtype=float) - cam.position)
    box = page.locator("canvas").first.bounding_box()
    f = 0.5 * box["height"] / np.tan(0.5 * cam.fov)
    return (box["x"] + 0.5 * box["width"] + f * pc[0] / pc[2], box["y"] + 0.5 * box["height"] + f * pc[1] / pc[2])


def _hue_sat(rgb):
    """Hue in [0, 1) and saturation of an ``(..., 3)`` RGB image."""
    c = rgb.astype(float) / 255.0
    mx, mn = c.max(-1), c.min(-1)
    d = np.where(mx > mn, mx - mn, 1.0)
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    h = np.where(mx == r, (g - b) / d % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4)) / 6.0
    return np.where(mx > mn, h, 0.0), np.where(mx > 0, (mx - mn) / np.where(mx > 0, mx, 1.0), 0.0)


def test_the_page_loads_and_renders_map_paths_robots_and_panels(scene, page, shots):
    time.sleep(8)  # SwiftShader renders a few frames a second
    out = shots / "scene.png"
    page.screenshot(path=str(out))
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    canvas = img[:, : VIEWPORT["width"] - 340]  # left of the panel
    assert len(np.unique(canvas.reshape(-1, 3), axis=0)) > 200  # not blank: shaded floor, grid, meshes
    hue, sat = _hue_sat(canvas)
    for rgb in PALETTE[:2]:  # both robots' colours (paths, bodies; lit, so compare hues) appear
        h0, _ = _hue_sat(rgb.reshape(1, 1, 3).astype(int))
        close = (np.abs((hue - h0[0, 0] + 0.5) % 1.0 - 0.5) < 0.03) & (sat > 0.4)
        assert close.sum() > 200, f"too few pixels of robot colour {rgb}"
    for text in ("Scenario", "Planning", "Playback", "Replan", "coordination"):  # the method auto ran
        assert page.get_by_text(text).first.is_visible()


def test_clicking_replan_produces_a_new_plan(scene, page):
    before = scene.session.plans_installed
    page.get_by_role("button", name="Replan", exact=True).click()
    wait_for(lambda: scene.session.plans_installed > before, what="a new plan")
    assert scene.session.state().timeline.current.result.solved


def test_dragging_a_goal_changes_that_robots_path(scene, page, shots):
    client = _client(scene)
    goal = scene.session.state().goals[1]  # robot b at (11.5, 5.5)
    _look_down(scene, client, (goal[0] - 1.5, goal[1]), 5.0)
    gizmo = scene.view.markers.handles["b"]
    scale = float(gizmo.scale)
    before = scene.session.plans_installed
    z = gizmo.position[2]
    grab = _pixel(page, client, (goal[0] + 0.92 * scale, goal[1], z))  # the x arrow's cone
    drop = _pixel(page, client, (goal[0] + 0.92 * scale - 3.0, goal[1], z))  # three metres to the left
    page.mouse.move(*grab)
    page.mouse.down()
    for k in range(1, 11):
        page.mouse.move(grab[0] + (drop[0] - grab[0]) * k / 10, grab[1] + (drop[1] - grab[1]) * k / 10)
        time.sleep(0.05)
    page.mouse.up()
    wait_for(lambda: scene.session.plans_installed > before, what="the replan after the drag")
    st = scene.session.state()
    np.testing.assert_allclose(st.goals[1], [8.5, 5.5])
    path_b = st.timeline.current.paths["b"]
    np.testing.assert_allclose(path_b[-1], [8.5, 5.5])
    np.testing.assert_allclose(st.timeline.current.paths["a"][-1], [11.5, 1.5])  # the other robot's goal stays
    time.sleep(2)
    page.screenshot(path=str(shots / "after-drag.png"))


def test_a_click_in_add_obstacle_mode_adds_an_obstacle_the_new_paths_avoid(scene, page, shots):
    client = _client(scene)
    _look_down(scene, client, (6.0, 3.5), 11.0)
    page.get_by_label("Add obstacle mode").check()
    wait_for(lambda: scene.view.panels.obstacle_mode.value, what="obstacle mode")
    time.sleep(0.5)
    before = scene.session.plans_installed
    target = (6, 1)  # (col, row) on robot a's lane
    page.mouse.click(*_pixel(page, client, (target[0] + 0.5, target[1] + 0.5, 0.0)))
    wait_for(lambda: scene.session.plans_installed > before, what="the replan after the click")
    st = scene.session.state()
    assert st.added == {(1, 6)}
    cells = st.scenario.grid.world_to_cell(st.timeline.current.paths["a"])
    assert not np.any(np.all(cells == [1, 6], axis=1))
    assert st.timeline.current.result.solved
    time.sleep(3)
    page.screenshot(path=str(shots / "after-obstacle.png"))


def test_a_second_client_sees_the_same_scene(scene, page, shots):
    audience = page.context.new_page()
    audience.goto(scene.url)
    # the handshake first (the guard accepts a second page of the same origin), then its panels: a second
    # software-rendered page beside the first loads slowly on a busy machine, hence the generous waits
    wait_for(lambda: len(scene.server.get_clients()) == 2, timeout=PAGE_LOAD_S, what="the second client")
    audience.get_by_role("button", name="Replan", exact=True).wait_for(timeout=PAGE_LOAD_S * 1e3)
    m = scene.session.state().timeline.current.result.metrics
    audience.get_by_text(f"makespan {m.makespan:.2f} s").wait_for(timeout=UPDATE_S * 1e3)  # the same plan
    assert audience.get_by_label("Add obstacle mode").is_checked()  # the same panels
    audience.screenshot(path=str(shots / "audience-before.png"))
    scene.session.seek(2.0)
    want = f"t = {2.0:.2f} s"
    audience.get_by_text(want).first.wait_for(timeout=UPDATE_S * 1e3)  # one clock for everyone
    page.get_by_text(want).first.wait_for(timeout=UPDATE_S * 1e3)
    time.sleep(4)
    audience.screenshot(path=str(shots / "audience.png"))
    audience.close()
