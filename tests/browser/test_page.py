"""The status page in Debian's Chromium, driven by Playwright, against the real server."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, Route, expect, sync_playwright

from tests.conftest import ARTIFACTS, ServerProcess

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield b
        b.close()


@pytest.fixture
def page(browser: Browser) -> Iterator[Page]:
    pg = browser.new_page(viewport={"width": 1280, "height": 800})
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg
    pg.close()
    assert not errors, errors


def field(page: Page, path: str, index: int | None = None):
    name = path if index is None else f"{path}.{index}"
    return page.locator(f'#config [name="{name}"]')


def test_page_shows_tracking_live_view_overlays_and_nodes(server: ServerProcess, page: Page) -> None:
    page.goto(server.base + "/")
    expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=10_000)
    expect(page.locator("#conn")).to_have_text("live", timeout=5_000)
    first = page.locator("#pseq").inner_text()
    expect(page.locator("#pseq")).not_to_have_text(first, timeout=3_000)  # the pose updates
    assert page.locator("#pz").inner_text() != "–"
    expect(page.locator("#pskel")).to_have_text("body tracker present", timeout=3_000)  # a healthy skeleton
    wrap = page.locator("#view-wrap")
    expect(wrap).not_to_have_attribute("data-seq", "-1", timeout=5_000)
    seq = wrap.get_attribute("data-seq")
    expect(wrap).not_to_have_attribute("data-seq", seq or "", timeout=3_000)  # the image updates
    assert int(wrap.get_attribute("data-clusters") or 0) >= 1  # skin clusters drawn
    assert int(wrap.get_attribute("data-joints") or 0) == 15  # the skeleton drawn
    # The depth noise the shape rules take off, as measured on the synthetic sensor (the model's own).
    expect(page.locator("#view-info")).to_contain_text("depth noise", timeout=3_000)
    noise = float(page.locator("#view-info").inner_text().split("depth noise ")[1].split(" ")[0])
    assert 0.7 < noise < 1.4
    # The canvas really holds an image: not one flat colour.
    spread = page.evaluate("""() => { const c = document.getElementById('view');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let lo = 255, hi = 0;
        for (let i = 0; i < d.length; i += 4) { lo = Math.min(lo, d[i]); hi = Math.max(hi, d[i]); }
        return hi - lo; }""")
    assert spread > 100
    expect(page.locator("#nodes tbody tr")).to_have_count(len(server.get("/api/health").json()["nodes"]))
    page.locator('#toggles input[data-ov="mask"]').uncheck()  # overlays toggle
    time.sleep(1.5)  # let the 30 s plots gather some points for the screenshot
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "status-page.png"), full_page=True)


def test_threshold_change_round_trips(server: ServerProcess, page: Page) -> None:
    original = server.get("/api/config").json()
    page.goto(server.base + "/")
    cr_lo = field(page, "skin.ycbcr.cr", 0)
    expect(cr_lo).to_have_value("135", timeout=10_000)
    try:
        cr_lo.fill("138")
        cr_lo.dispatch_event("change")
        expect(page.locator("#config-status")).to_have_text("saved skin.ycbcr.cr", timeout=5_000)
        assert server.get("/api/config").json()["skin"]["ycbcr"]["cr"] == [138.0, 180.0]
    finally:
        server.patch("/api/config", original)


def test_calibration_from_the_face_and_from_a_drawn_box_previews_then_applies(server: ServerProcess,
                                                                            page: Page) -> None:
    original = server.get("/api/config").json()
    page.goto(server.base + "/")
    expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=10_000)
    expect(page.locator("#view-wrap")).not_to_have_attribute("data-seq", "-1", timeout=5_000)
    try:
        page.locator("#calib-face").click()
        expect(page.locator("#calib-info")).to_contain_text("from the face", timeout=5_000)
        pct = float(page.locator("#calib-preview").get_attribute("data-skin-pct") or "nan")
        assert 0.0 < pct < 50.0  # a mask that is neither empty nor everything
        # A box drawn on the live image (over the person) works the same way.
        page.locator("#calib-box").click()
        box = page.locator("#view").bounding_box()
        assert box is not None
        page.mouse.move(box["x"] + box["width"] * 0.2, box["y"] + box["height"] * 0.1)
        page.mouse.down()
        page.mouse.move(box["x"] + box["width"] * 0.8, box["y"] + box["height"] * 0.9, steps=4)
        page.mouse.up()
        expect(page.locator("#calib-info")).to_contain_text("from the box", timeout=5_000)
        page.locator("#calib-face").click()
        expect(page.locator("#calib-info")).to_contain_text("from the face", timeout=5_000)
        page.locator("#calib-apply").click()
        expect(page.locator("#calib-info")).to_contain_text("applied (calibration.mode fixed)", timeout=5_000)
        cal = server.get("/api/config").json()["skin"]["calibration"]
        assert cal["mode"] == "fixed" and len(cal["crcb_mean"]) == 2 and len(cal["crcb_cov"]) == 3
        expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=5_000)
    finally:
        server.patch("/api/config", original)


def test_invalid_value_shows_the_server_error_and_changes_nothing(server: ServerProcess, page: Page) -> None:
    before = server.get("/api/config").json()
    page.goto(server.base + "/")
    near = field(page, "skin.depth.near_m")
    expect(near).to_have_value("0.5", timeout=10_000)
    near.fill("5")  # above far_m: the server refuses the pair
    near.dispatch_event("change")
    err = page.locator('#config .err[data-err-for="skin.depth.near_m"]')
    expect(err).to_contain_text("skin.depth", timeout=5_000)
    expect(err).to_contain_text("must be below far_m")
    expect(near).to_have_value("0.5")  # the running value is shown again
    assert server.get("/api/config").json() == before


def test_badge_turns_waiting_when_the_skin_is_hidden(server: ServerProcess, browser: Browser) -> None:
    original = server.get("/api/config").json()
    page = browser.new_page(viewport={"width": 800, "height": 1100})  # tablet-sized
    page.goto(server.base + "/")
    expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=10_000)
    assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth + 1")  # no sideways scroll
    try:
        server.patch("/api/config", {"skin": {"depth": {"near_m": 4.0, "far_m": 4.5}}})
        expect(page.locator("#badge")).to_have_attribute("data-state", "waiting", timeout=5_000)
        expect(page.locator("#reason")).to_contain_text("skin")
    finally:
        server.patch("/api/config", original)
    expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=5_000)
    page.close()


def test_skin_only_positions_are_shown_as_such(server: ServerProcess, page: Page) -> None:
    # Under the car the body tracker loses the person: positions rest on skin alone part of the time.
    original = server.get("/api/config").json()
    page.goto(server.base + "/")
    expect(page.locator("#pskel")).to_have_text("body tracker present", timeout=10_000)
    try:
        assert server.patch("/api/config", {"source": {"scenario": "under_car"}}).status_code == 200
        expect(page.locator("#pskel")).to_contain_text("skin only in", timeout=15_000)
        expect(page.locator("#pskel")).to_have_class("warn")
    finally:
        server.patch("/api/config", original)
    expect(page.locator("#pskel")).to_have_text("body tracker present", timeout=15_000)
    expect(page.locator("#pskel")).not_to_have_class("warn")


def test_page_reconnects_after_a_server_restart(tmp_path: Path, browser: Browser) -> None:
    srv = ServerProcess(tmp_path)
    srv.start()
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    try:
        page.goto(srv.base + "/")
        expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=10_000)
        srv.stop()
        expect(page.locator("#conn")).to_have_text("reconnecting…", timeout=5_000)
        expect(page.locator("#badge")).to_have_attribute("data-state", "error", timeout=5_000)
        srv.start()
        expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=15_000)
        expect(page.locator("#conn")).to_have_text("live", timeout=10_000)
        seq = page.locator("#view-wrap").get_attribute("data-seq")
        expect(page.locator("#view-wrap")).not_to_have_attribute("data-seq", seq or "", timeout=5_000)
    finally:
        page.close()
        srv.stop()


def test_api_pages_render_with_the_network_blocked(server: ServerProcess, browser: Browser) -> None:
    """/docs and /redoc on a robot's offline network: every request off this server is refused."""
    ctx = browser.new_context()
    blocked: list[str] = []

    def only_local(route: Route) -> None:
        if route.request.url.startswith(server.base):
            route.continue_()
        else:
            blocked.append(route.request.url)
            route.abort()

    ctx.route("**/*", only_local)
    page = ctx.new_page()
    try:
        page.goto(server.base + "/docs")
        expect(page.locator(".swagger-ui .info .title")).to_contain_text("handtrack", timeout=15000)
        expect(page.locator(".opblock-summary-path").first).to_be_visible()  # the operations, from openapi.json
        page.goto(server.base + "/redoc")
        expect(page.locator("h1")).to_contain_text("handtrack", timeout=15000)
        page.screenshot(path=str(ARTIFACTS / "docs_offline.png"))
    finally:
        ctx.close()
    assert not [u for u in blocked if u.endswith((".js", ".css"))], blocked  # nothing the pages need


ROSLIB = Path(__file__).resolve().parents[2] / ".cache" / "roslib" / "roslib-1.4.1.min.js"


def roslibjs(server: ServerProcess, page: Page, body: str) -> Any:
    """Run ``body`` (JavaScript with ``ros`` connected, ``done(value)`` and ``fail(why)``) with
    roslibjs 1.4 (npm roslib, fetched by scripts/setup.sh --test) on the status page's origin."""
    assert ROSLIB.is_file(), "run scripts/setup.sh --test (fetches roslibjs)"
    page.goto(server.base + "/")
    page.add_script_tag(path=str(ROSLIB))
    return page.evaluate("""([url, body]) => new Promise((resolve, reject) => {
        const ros = new ROSLIB.Ros({url});
        const timer = setTimeout(() => reject('timeout'), 10000);
        const done = (v) => { clearTimeout(timer); ros.close(); resolve(v); };
        const fail = (why) => { clearTimeout(timer); reject(why); };
        ros.on('error', (e) => fail('connection error'));
        ros.on('connection', () => new Function('ros', 'done', 'fail', body)(ros, done, fail));
    })""", [server.ws_base + "/rosbridge", body])


def test_roslibjs_discovers_topics_and_subscribes(server: ServerProcess, page: Page) -> None:
    """roslibjs in Chromium: getTopics (the /rosapi/topics service), getTopicType, and a
    /hand_followed subscription."""
    got = roslibjs(server, page, """
        ros.getTopics((res) => {
          ros.getTopicType('/tf', (tfType) => {
            const hand = new ROSLIB.Topic({ros, name: '/hand_followed', messageType: 'geometry_msgs/PointStamped'});
            hand.subscribe((m) => {
              hand.unsubscribe();
              done({topics: res.topics, types: res.types, tfType, point: m.point, frame: m.header.frame_id});
            });
          }, (e) => fail('topic_type: ' + e));
        }, (e) => fail('topics: ' + e));""")
    assert {"/hand_followed", "/object", "/tf"} <= set(got["topics"])
    assert got["types"][got["topics"].index("/hand_followed")] == "geometry_msgs/PointStamped"
    assert got["tfType"] == "tf2_msgs/TFMessage"
    assert set(got["point"]) == {"x", "y", "z"} and got["frame"] == "camera"


def test_roslibjs_reads_typedefs_and_parameters(server: ServerProcess, page: Page) -> None:
    """roslibjs's other rosapi calls in Chromium: getMessageDetails, its own decodeTypeDefs on the
    answer (the typedefs are in the form it expects), getParams and a Param's value."""
    got = roslibjs(server, page, """
        ros.getMessageDetails('geometry_msgs/PointStamped', (defs) => {
          const decoded = ros.decodeTypeDefs(defs);
          ros.getParams((names) => {
            new ROSLIB.Param({ros, name: '/handtrack/hand/gate_m'}).get((gate) => done({decoded, names, gate}));
          }, (e) => fail('params: ' + e));
        }, (e) => fail('message_details: ' + e));""")
    # decodeTypeDefs turns the typedefs into the message's nested layout
    assert set(got["decoded"]) == {"header", "point"}
    assert set(got["decoded"]["point"]) == {"x", "y", "z"} and "frame_id" in got["decoded"]["header"]
    assert "/handtrack/hand/gate_m" in got["names"]
    assert got["gate"] == server.get("/api/config").json()["hand"]["gate_m"]
