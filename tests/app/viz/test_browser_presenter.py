"""The presenter's scene in a real browser (Playwright, Debian's /usr/bin/chromium, headless): the REST app with
the scene in its lifespan (as ``fleetplan serve``), one page for the module.

What the browser holds is read from the websocket frames it receives (viser's wire format: a zstd-compressed
msgpack window of messages), so "no stale label" is checked on the client's side, not only on the server's.
"""

from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path

import imageio.v3 as iio
import msgspec.msgpack
import numpy as np
import pytest
import zstandard
from fastapi.testclient import TestClient
from PIL import Image

from app.api import create_app
from app.viz import start_scene
from planner import load_scenario, scenario_to_dict

from .chromium import BROWSER_MARKS, scene_page, wait_for

pytestmark = BROWSER_MARKS


def _wait_wire(page, cond, timeout=60.0, what="condition"):
    """Wait for ``cond`` on what the page's websocket delivered. Playwright's sync API dispatches events (the
    frames :class:`WireLog` reads) only while this thread is inside a Playwright call, so the wait idles in
    ``page.wait_for_timeout``, never in ``time.sleep`` (that would freeze the log at its last value)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = cond()
        if value:
            return value
        page.wait_for_timeout(100)
    raise AssertionError(f"timed out waiting for {what}")


class WireLog:
    """The scene nodes the browser has been sent and not told to remove, by message type."""

    def __init__(self) -> None:
        self.nodes: dict[str, str] = {}
        self._lock = threading.Lock()
        self._zstd = zstandard.ZstdDecompressor()

    def on_frame(self, payload) -> None:
        if not isinstance(payload, bytes | bytearray) or len(payload) < 16:
            return
        size = int.from_bytes(payload[0:8], "little")
        clen = int.from_bytes(payload[8:16], "little")
        try:
            window = msgspec.msgpack.decode(self._zstd.decompress(bytes(payload[16 : 16 + clen]), max_output_size=size))
        except Exception:
            return
        with self._lock:
            for m in window.get("messages", ()):
                kind, name = m.get("type"), m.get("name")
                if kind == "RemoveSceneNodeMessage" and isinstance(name, str):
                    for n in [n for n in self.nodes if n == name or n.startswith(name.rstrip("/") + "/")]:
                        del self.nodes[n]
                elif kind == "ResetSceneMessage":
                    self.nodes.clear()
                elif isinstance(kind, str) and kind.endswith("Message") and isinstance(name, str) and "props" in m:
                    self.nodes[name] = kind

    def labels(self) -> set[str]:
        with self._lock:
            return {n for n, k in self.nodes.items() if k == "LabelMessage"}


@pytest.fixture(scope="module")
def app(service, tmp_path_factory):
    """The REST app on the shared service, the scene started in its lifespan on a free port (crossing)."""
    tmp = tmp_path_factory.mktemp("presenter")
    settings = service.settings.model_copy(
        update={
            "db_path": tmp / "s.sqlite3",
            "viz_port": 0,
            "default_scenario": "crossing",
            "recordings_dir": tmp / "recordings",
        }
    )
    with TestClient(
        create_app(settings, service=service, scene_factory=start_scene), base_url="http://127.0.0.1"
    ) as client:
        scene = client.app.state.scene
        assert scene.session.wait_idle(60)
        yield client, scene


@pytest.fixture(scope="module")
def browser(app):
    _, scene = app
    wire = WireLog()
    profile = Path(scene.view.recordings).parent / "chromium"

    def listen(pg) -> None:
        pg.on("websocket", lambda ws: ws.on("framereceived", wire.on_frame))

    with scene_page(profile, scene.url, ready_s=30.0, on_page=listen) as pg:
        wait_for(lambda: scene.server.get_clients(), what="the browser client")
        client = next(iter(scene.server.get_clients().values()))
        wait_for(lambda: client.camera.image_height > 0, what="the browser's camera")
        time.sleep(3)
        for button in pg.locator(".mantine-Notification-root button").all():
            with contextlib.suppress(Exception):  # the "software WebGL rendering" notice; it may close itself
                button.click(timeout=2_000)
        yield pg, wire, client


def _click(locator):
    """Click as a user does, without waiting for navigations (none happen; a busy software renderer can make
    Playwright's wait for them time out)."""
    locator.click(no_wait_after=True, timeout=60_000)


def _pick(page, handle, option):
    """Choose ``option`` in a viser dropdown as a user does: open it, click the option."""
    _click(page.locator(f"[id='{handle._impl.uuid}']"))
    _click(page.get_by_role("option", name=option, exact=True))


def test_switching_scenario_leaves_no_stale_label(app, browser, shots):
    _, scene = app
    page, wire, _ = browser
    # crossing's 3 robots planned by the coordination planner: a 3D diagram with labels (auto may choose another)
    scene.session.set_method("coordination")
    scene.session.replan(from_start=True)
    assert scene.session.wait_idle(60)
    assert scene.session.state().timeline.current.diagnostics is not None

    def crossing_labels():  # crossing has 3 robots: a 3D diagram with labels too (drawn with the plan)
        labels = wire.labels()
        return {"/markers/labels/r1", "/robots/labels/r1"} <= labels and any(
            n.startswith("/diagram/labels/") for n in labels
        )

    _wait_wire(page, crossing_labels, what="crossing's labels and its 3D diagram's")
    _pick(page, scene.view.panels.scenario, "corridor-bay")
    wait_for(lambda: scene.session.state().scenario.name == "corridor-bay", what="the switch")
    assert scene.session.wait_idle(60)
    want = {"/markers/labels/west", "/markers/labels/east", "/robots/labels/west", "/robots/labels/east"}
    try:
        _wait_wire(page, lambda: wire.labels() == want, what="only corridor-bay's labels in the browser")
    except AssertionError:
        raise AssertionError(f"the browser holds the labels {sorted(wire.labels())}") from None
    time.sleep(4)
    page.screenshot(path=str(shots / "switched.png"))


def test_the_picker_lists_a_scenario_saved_through_the_api(app, browser):
    client, scene = app
    page, _, _ = browser
    doc = scenario_to_dict(load_scenario("static_maps/arena.json").replace(name="from-the-api"))
    r = client.post("/api/scenarios", json=doc)
    assert r.status_code in (200, 201), r.text
    wait_for(lambda: "saved: from-the-api" in scene.view.panels.scenario.options, what="the picker to refresh")
    _click(page.locator(f"[id='{scene.view.panels.scenario._impl.uuid}']"))
    page.get_by_role("option", name="saved: from-the-api").wait_for(timeout=10_000)
    page.keyboard.press("Escape")


def test_reset_step_and_replan_from_t0(app, browser):
    _, scene = app
    page, _, _ = browser
    session = scene.session
    session.play(False)
    session.seek(4.0)
    _click(page.get_by_role("button", name="Reset t = 0"))
    wait_for(lambda: session.state().playback.t == 0.0, what="the reset")
    _click(page.get_by_role("button", name="▶ step"))
    wait_for(lambda: session.state().playback.t == pytest.approx(0.5), what="a step forward")
    page.mouse.click(200, 700)  # focus the scene, not a text field
    page.keyboard.press("ArrowRight")  # the hotkey
    wait_for(lambda: session.state().playback.t == pytest.approx(1.0), what="the → hotkey")
    page.keyboard.press("r")
    wait_for(lambda: session.state().playback.t == 0.0, what="the r hotkey")
    session.seek(3.0)
    session.set_method("independent")
    before = session.plans_installed
    _click(page.get_by_role("button", name="Replan from t = 0"))
    wait_for(lambda: session.plans_installed > before, what="the replan")
    st = session.state()
    assert len(st.timeline.segments) == 1 and st.timeline.current.t0 == 0.0
    assert st.timeline.current.result.method == "independent" and st.playback.t == 0.0


def _camera(client):
    return np.array(client.camera.position, dtype=float), np.array(client.camera.look_at, dtype=float)


def _camera_at_rest(client, dt: float = 0.5):
    """The camera's (position, look_at) if it did not move during ``dt`` seconds, else None."""
    a = _camera(client)
    time.sleep(dt)
    b = _camera(client)
    return b if np.allclose(a[0], b[0], atol=1e-4) and np.allclose(a[1], b[1], atol=1e-4) else None


def test_camera_presets_change_the_view(app, browser, shots):
    page, _, client = browser
    t_set = time.time()
    _click(page.get_by_role("button", name="top-down 2D"))

    def top_down():
        if client.camera.update_timestamp <= t_set:
            return False
        pos, look = _camera(client)
        d = pos - look
        return np.degrees(np.arcsin(d[2] / np.linalg.norm(d))) > 88.0

    wait_for(top_down, what="a top-down camera reported by the browser")
    time.sleep(3)
    page.screenshot(path=str(shots / "top-down.png"))
    t_set = time.time()
    _click(page.get_by_role("button", name="fit to map"))

    def fitted():
        if client.camera.update_timestamp <= t_set:
            return False
        pos, look = _camera(client)
        d = pos - look
        return (
            45.0 < np.degrees(np.arcsin(d[2] / np.linalg.norm(d))) < 80.0
        )  # 72° above a grid map (50–55°: terrain, diagram)

    wait_for(fitted, what="the fitted camera")
    time.sleep(3)
    page.screenshot(path=str(shots / "fitted.png"))
    a = np.asarray(Image.open(shots / "top-down.png").convert("L"), dtype=float)[:, :900]
    b = np.asarray(Image.open(shots / "fitted.png").convert("L"), dtype=float)[:, :900]
    assert np.mean(np.abs(a - b) > 30) > 0.05  # the picture changed, not only the numbers


def test_follow_keeps_the_camera_on_the_robot_and_its_view_direction(app, browser):
    """The camera used to drift off the followed robot and turn a little at every update (look_at was set before
    the position, and viser moves look_at along with a new position)."""
    _, scene = app
    page, _, client = browser
    session = scene.session
    _click(page.get_by_role("button", name="fit to map"))
    assert session.wait_idle(60)  # a replan still running (an earlier test's) holds the clock at its splice
    session.play(False)
    before = session.plans_installed  # an earlier test leaves an `independent` plan, which may not drive at all
    session.set_method("prioritized")
    _click(page.get_by_role("button", name="Replan from t = 0"))
    wait_for(lambda: session.plans_installed > before, timeout=60, what="a prioritized plan")
    session.seek(0.0)
    st = session.state()
    k = int(np.argmax(np.linalg.norm(st.timeline.positions(3.0) - st.timeline.positions(0.0), axis=1)))
    rid = st.scenario.robots[k].id  # the robot that drives furthest in the first seconds
    _pick(page, scene.view.panels.robot, rid)
    wait_for(lambda: scene.view.options.selected == rid, what="the selection")
    # the camera at rest ("fit to map" animates; under load a fixed sleep was not always enough)
    pos, look = wait_for(lambda: _camera_at_rest(client), timeout=20, what="the camera at rest")
    offset = pos - look
    _click(page.get_by_label("Follow the selected robot", exact=True))
    wait_for(lambda: scene.view.options.follow, what="follow on")
    session.play(True)
    time.sleep(4.0)
    session.play(False)
    st = session.state()
    robot = st.timeline.positions(st.playback.t)[k]
    moved = np.linalg.norm(robot - st.timeline.positions(0.0)[k])
    assert moved > 1.0, f"{rid} drove {moved:.2f} m by t = {st.playback.t:.2f} s"

    seen = []

    def on_the_robot():
        p, lk = _camera(client)
        seen[:] = [p, lk]
        return np.linalg.norm(lk[:2] - robot) < 0.05 and np.allclose(p - lk, offset, atol=0.05)

    try:
        wait_for(on_the_robot, timeout=20, what="the camera on the robot, its view kept")
    except AssertionError as exc:
        p, lk = seen
        raise AssertionError(
            f"{exc}: robot {rid} at {robot.round(3)}, camera looks at {lk.round(3)} from {p.round(3)} "
            f"(offset {(p - lk).round(3)}, before follow {offset.round(3)})"
        ) from None
    finally:
        _click(page.get_by_label("Follow the selected robot", exact=True))
        _pick(page, scene.view.panels.robot, "—")


@pytest.mark.parametrize("fmt", ["gif", "mp4"])
def test_record_writes_a_playable_file_of_several_frames(app, browser, fmt):
    _, scene = app
    page, _, _ = browser
    panels = scene.view.panels
    if scene.session.state().timeline.current.result.method != "auto":
        scene.session.set_method("auto")  # corridor-bay: a plan in which the robots move
        scene.session.replan(from_start=True)
        assert scene.session.wait_idle(60)
    assert scene.session.state().timeline.current.result.solved
    panels.record_format.value = fmt
    panels.record_seconds.value = 1.0
    panels.record_fps.value = 3.0
    scene.session.seek(1e9)  # at the end of the run, Record starts from t = 0
    before = scene.view.last_recording
    with page.expect_download(timeout=240_000) as download:  # straight into the browser's downloads
        _click(page.get_by_role("button", name="Record", exact=True))
    out = wait_for(
        lambda: scene.view.last_recording if scene.view.last_recording != before else None,
        timeout=30,
        what="the recording",
    )
    assert out.suffix == f".{fmt}" and out.exists() and download.value.suggested_filename == out.name
    frames = iio.imread(out, index=None)
    assert frames.ndim == 4 and len(frames) == 4  # 1 s at 3 frames/s: t = 0, 1/3, 2/3, 1 (robots start at once)
    assert frames.shape[1] > 100 and frames.shape[2] > 100
    _, _, client = browser
    assert frames.shape[2] <= 0.75 * client.camera.image_width + 2  # without the strip the panel covers
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.1  # the robots moved


def test_a_png_snapshot_is_written(app, browser):
    _, scene = app
    page, _, _ = browser
    folder = Path(scene.view.recordings)
    before = set(folder.glob("snapshot-*.png")) if folder.exists() else set()
    with page.expect_download(timeout=90_000) as download:
        _click(page.get_by_role("button", name="PNG snapshot"))
    new = wait_for(lambda: set(folder.glob("snapshot-*.png")) - before, timeout=30, what="the snapshot")
    assert download.value.suggested_filename == next(iter(new)).name
    img = iio.imread(next(iter(new)))
    assert img.shape[0] > 100 and len(np.unique(img.reshape(-1, img.shape[-1]), axis=0)) > 50
