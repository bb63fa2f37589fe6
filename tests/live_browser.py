"""Helpers for the browser tests of the live app (Playwright, Debian's Chromium; no download)."""

from __future__ import annotations

import socket
import time

import numpy as np

from rehabctl.live.latency import CHROMIUM, PANEL_PX, axis_pixels, y_arrow  # noqa: F401

VIEWPORT = {"width": 1100, "height": 720}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch(playwright):
    """A headless Chromium with a fresh user-data dir (a persistent context)."""
    from rehabctl.live.latency import launch as _launch

    return _launch(playwright, (VIEWPORT["width"], VIEWPORT["height"]))


def wait_for(cond, timeout: float = 10.0, every: float = 0.05):
    """Poll ``cond()`` until truthy (returned) or ``timeout`` s (then its last value)."""
    t_end = time.monotonic() + timeout
    v = cond()
    while not v and time.monotonic() < t_end:
        time.sleep(every)
        v = cond()
    return v


def click_button(page, label: str) -> None:
    """Click the viser button with this label (its text) as a person would.

    Playwright's actionability checks stay on (visible, stable over two animation frames,
    enabled, not covered): a forced click is aimed at where the button was when it was looked
    up, and a panel or modal that is still growing has moved it by then (the click lands
    beside it, or on a modal's overlay). Frames are rare with software WebGL on a loaded
    machine: hence the long timeout, not a skipped check."""
    page.locator("button:visible", has_text=label).first.click(timeout=90_000)


def select(page, label: str, option: str) -> None:
    """Choose ``option`` in the viser dropdown labelled ``label``."""
    box = page.locator(f"label:text-is('{label}')").first
    target = box.get_attribute("for", timeout=90_000)
    # long timeouts: on a loaded 2-core machine the page's software WebGL can hold the
    # renderer; actionability checks on (see click_button): the option list opens animated
    page.locator(f"[id='{target}']").click(timeout=90_000)
    page.get_by_role("option", name=option, exact=True).click(timeout=90_000)


def set_number(page, label: str, value: str) -> None:
    """Type ``value`` into the number box next to the slider labelled ``label`` (Enter)."""
    box = (
        input_for(page, label)
        .locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
        .locator(".mantine-NumberInput-root input")
        .first
    )
    box.fill(value, timeout=90_000)
    box.press("Enter", timeout=90_000)


def canvas_variance(png: bytes, panel_px: int = PANEL_PX) -> float:
    """Pixel variance of a screenshot's 3-D view (the control panel on the right excluded)."""
    import io

    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)
    return float(img[:, : img.shape[1] - panel_px].var())


def input_for(page, label: str):
    """The input element labelled ``label`` (viser text inputs: <label for=id>)."""
    row = page.locator(f"label:text-is('{label}')").first.locator(
        "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]"
    )
    return row.locator("input").first
