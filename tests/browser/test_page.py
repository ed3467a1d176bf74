"""The status page in Debian's Chromium, driven by Playwright, against the real server."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, expect, sync_playwright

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


def test_page_shows_tracking_live_pose_and_nodes(server: ServerProcess, browser: Browser) -> None:
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(server.base + "/")
    expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=10_000)
    expect(page.locator("#conn")).to_have_text("live", timeout=5_000)
    first = page.locator("#pseq").inner_text()
    expect(page.locator("#pseq")).not_to_have_text(first, timeout=3_000)  # the pose updates
    assert page.locator("#pz").inner_text() != "–"
    expect(page.locator("#nodes tbody tr")).to_have_count(len(server.get("/api/health").json()["nodes"]))
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "status-page.png"), full_page=True)
    page.close()


def test_badge_turns_waiting_when_the_skin_is_hidden(server: ServerProcess, browser: Browser) -> None:
    original = server.get("/api/config").json()
    page = browser.new_page(viewport={"width": 800, "height": 1100})
    page.goto(server.base + "/")
    expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=10_000)
    try:
        server.patch("/api/config", {"skin": {"depth": {"near_m": 4.0, "far_m": 4.5}}})
        expect(page.locator("#badge")).to_have_attribute("data-state", "waiting", timeout=5_000)
        expect(page.locator("#reason")).to_contain_text("skin")
    finally:
        server.patch("/api/config", original)
    expect(page.locator("#badge")).to_have_attribute("data-state", "tracking", timeout=5_000)
    page.close()
