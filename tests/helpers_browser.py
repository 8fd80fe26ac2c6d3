"""Headless Chromium (Debian's, never a downloaded one) driven by Playwright, and image checks
on its screenshots, for the viewer tests.

Chromium is optional on a developer's machine: :func:`require_browser` (called by every test
that starts it) skips the test with one line naming the Debian package, or fails it when
``ROPEARM_REQUIRE_SYSTEM=1`` (CI), see ``helpers_system.py``. The same goes for a font:
Chromium exits at once on a machine without any (``apt-get install --no-install-recommends
chromium`` brings none), so the tests need Debian's ``fonts-dejavu-core``, which CI installs.
"""

from __future__ import annotations

import io
import os
import socket
import time
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from urllib.parse import urlparse

import numpy as np
import pytest
from helpers_system import STRICT_ENV, require_program, strict

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_PACKAGE = "chromium"
FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"
FONT_PACKAGE = "fonts-dejavu-core"
BROWSER_TESTS = "the viewer's browser tests"
CHROMIUM_ARGS = [
    "--headless=new",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-gpu-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
VIEWPORT = {"width": 1280, "height": 800}


def free_port() -> int:
    """A port of 127.0.0.1 free right now (prefer port 0 where the server reports its port)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def require_font() -> str:
    """The path of the DejaVu Sans font; else skip the calling test with one line naming the
    Debian package (a failure when ``ROPEARM_REQUIRE_SYSTEM`` is set), like
    :func:`helpers_system.require_program`."""
    if os.path.isfile(FONT):
        return FONT
    text = f"{BROWSER_TESTS} needs {FONT}: install the Debian package {FONT_PACKAGE!r}"
    if strict():
        pytest.fail(f"{text}; {STRICT_ENV} is set, so this is a failure, not a skip")
    pytest.skip(text)


def require_browser() -> str:
    """The path of Debian's Chromium, with a font to start; else skip (or, in CI, fail) the
    calling test with one line naming the missing Debian package."""
    path = require_program(CHROMIUM, CHROMIUM_PACKAGE, BROWSER_TESTS)
    require_font()
    return path


def launch(playwright):
    """Debian's chromium, headless, WebGL in software (SwiftShader); skips the test (see
    :func:`require_browser`) on a machine without it."""
    path = require_browser()
    return playwright.chromium.launch(executable_path=path, args=CHROMIUM_ARGS)


@contextmanager
def chromium_browser() -> Iterator:
    """A launched headless Chromium for the duration of the ``with`` block (skips the test
    without it or without a font, see :func:`require_browser`)."""
    require_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


class OfflineGuard:
    """A Playwright route that aborts every request leaving the machine and records it.

    Allowed: loopback http/ws, ``file:``, ``data:`` and ``blob:`` URLs."""

    def __init__(self) -> None:
        self.blocked: list[str] = []
        self.seen: list[str] = []

    @staticmethod
    def is_local(url: str) -> bool:
        u = urlparse(url)
        if u.scheme in ("file", "data", "blob", "about"):
            return True
        return u.hostname in ("127.0.0.1", "localhost", "::1")

    def install(self, context) -> OfflineGuard:
        def handle(route) -> None:
            url = route.request.url
            self.seen.append(url)
            if self.is_local(url):
                route.continue_()
            else:
                self.blocked.append(url)
                route.abort()

        context.route("**/*", handle)
        return self

    def watch(self, page) -> None:
        """Record the page's websocket connections too (routes do not see them)."""
        page.on("websocket", lambda ws: self.seen.append(ws.url))

    def assert_offline(self) -> None:
        assert self.seen, "the offline guard saw no request at all (not installed?)"
        assert not self.blocked, f"the page tried to reach the network: {self.blocked}"
        foreign = [u for u in self.seen if not self.is_local(u)]
        assert not foreign, f"non-loopback connections: {foreign}"


def laid_out_charts(page) -> int:
    """How many uPlot charts of the page have a drawn canvas larger than 100 x 50 px."""
    return page.locator(".uplot canvas").evaluate_all(
        "els => els.filter((e) => e.width > 100 && e.height > 50).length"
    )


def _truthy(value: object) -> bool:
    if isinstance(value, np.ndarray):  # an image: success once one is returned
        return True
    return bool(value)


def wait_for(predicate: Callable[[], object], timeout: float, what: str, poll: float = 0.05):
    """Poll ``predicate`` until it returns a truthy value (returned) or fail after
    ``timeout`` seconds, naming ``what``."""
    deadline = time.monotonic() + timeout
    last_exc: Exception | None = None
    while time.monotonic() < deadline:
        try:
            value = predicate()
            if _truthy(value):
                return value
        except Exception as exc:  # page still loading
            last_exc = exc
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what} ({last_exc})")


def wait_http(url: str, timeout: float = 60.0) -> None:
    def ok() -> bool:
        with urllib.request.urlopen(url, timeout=2) as r:
            return r.status == 200

    wait_for(ok, timeout, f"HTTP 200 from {url}", poll=0.2)


SCENE_HAS = """(names) => {
  const st = window.__viserSceneTree;
  if (!st) return false;
  const keys = Object.keys(st.getState());
  return names.every((n) => keys.some((k) => k === n || k.endsWith(n)));
}"""
RENDER_FRAMES = """() => (window.__viserTestpoints && window.__viserTestpoints.rendererInfo)
  ? window.__viserTestpoints.rendererInfo.render.frame : 0"""


def wait_rendered(page, names: list[str], timeout: float = 60.0, frames: int = 3) -> None:
    """Wait until the scene tree holds ``names`` and WebGL drew ``frames`` more frames."""
    page.wait_for_function(SCENE_HAS, arg=names, timeout=timeout * 1e3)
    start = page.evaluate(RENDER_FRAMES)
    page.wait_for_function(f"() => ({RENDER_FRAMES})() >= {start + frames}", timeout=timeout * 1e3)


def screenshot(page, path=None) -> np.ndarray:
    """The page as an RGB array (H, W, 3) uint8 (also saved to ``path``)."""
    from PIL import Image

    png = page.screenshot(path=str(path) if path else None)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def region(img: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """Crop by fractions (x0, y0, x1, y1) of the width and height."""
    h, w = img.shape[:2]
    x0, y0, x1, y1 = box
    return img[int(y0 * h) : int(y1 * h), int(x0 * w) : int(x1 * w)]


def coloured_fraction(img: np.ndarray, chroma: int = 45) -> float:
    """Fraction of pixels with colour (max - min channel >= ``chroma``): the arm's links,
    joints and ropes; the white background, the grey grid and platform do not count."""
    c = img.astype(int)
    return float(np.mean(c.max(axis=2) - c.min(axis=2) >= chroma))


def changed_fraction(a: np.ndarray, b: np.ndarray, threshold: int = 30) -> float:
    """Fraction of pixels whose largest channel difference exceeds ``threshold``."""
    return float(np.mean(np.abs(a.astype(int) - b.astype(int)).max(axis=2) > threshold))


def set_slider(page, label: str, value: float) -> None:
    """Type ``value`` into the number box of the Viser slider labelled ``label``."""
    row = page.locator("label", has_text=label).locator("xpath=ancestor::div[.//input][1]")
    box = row.locator("input[type=text]")
    box.fill(f"{value:g}")
    box.press("Enter")
