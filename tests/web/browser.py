"""Debian's chromium under Playwright, for the browser test and the docs screenshot.

No ``playwright install``: the browser is /usr/bin/chromium from apt, launched with a fresh
user-data dir and without any background networking.
"""

from __future__ import annotations

import importlib.util
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 1680, "height": 1050}


def browser_missing() -> str | None:
    """Why the browser cannot run here (no chromium, no playwright), or None."""
    if not CHROMIUM.exists():
        return f"{CHROMIUM} is missing (apt-get install chromium)"
    if importlib.util.find_spec("playwright") is None:
        return "playwright is missing (python3 -m pip install playwright)"
    return None


@contextmanager
def chromium_page(timeout_s: float = 30.0):
    """A fresh page in headless chromium at VIEWPORT; console errors collect in ``page.errors``."""
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="mavhexa-chromium-")
    try:
        with sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                profile, executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True,
                viewport=VIEWPORT, timeout=timeout_s * 1000, accept_downloads=True)
            try:
                page = context.new_page()
                page.set_default_timeout(timeout_s * 1000)
                page.errors = []
                page.on("console", lambda m: m.type == "error" and page.errors.append(m.text))
                page.on("pageerror", lambda e: page.errors.append(str(e)))
                yield page
            finally:
                context.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def sim_time(page) -> float:
    """The simulation time of the newest frame the page has, s (-1 before the first)."""
    return page.evaluate("window.mavhexa.latest ? window.mavhexa.latest.time_s : -1")


def wait_sim_time(page, t_s: float, timeout_s: float) -> None:
    """Wait until the page has a frame at simulation time >= t_s."""
    page.wait_for_function("(t) => window.mavhexa.latest && window.mavhexa.latest.time_s >= t",
                           arg=t_s, timeout=timeout_s * 1000, polling=50)
