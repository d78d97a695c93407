"""report.html in a real headless browser (Debian's chromium), with the network blocked.

Skips, saying why, where chromium or playwright is missing; `.ci/run` installs chromium.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# the flags that work headless as root on these machines; software WebGL (SwiftShader)
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def _browser():
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium; .ci/run does it)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install -e '.[test]')")
    return sync_playwright


def test_report_opens_offline_without_errors_and_draws(phantom_outputs, tmp_path):
    sync_playwright = _browser()
    from matplotlib import image as mpimg

    _, out = phantom_outputs
    report = out / "report.html"
    assert report.stat().st_size < 10 * 2**20  # the limit for the phantom
    problems, outside = [], []
    shot = tmp_path / "report.png"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        try:
            ctx = browser.new_context(viewport={"width": 1400, "height": 820}, offline=True)

            def block(route):  # anything not in the file itself would be a network fetch
                outside.append(route.request.url)
                route.abort()

            ctx.route("http*://**/*", block)
            page = ctx.new_page()
            page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: problems.append(str(e)))
            page.goto(report.as_uri(), wait_until="load")
            page.wait_for_selector("#scene .gl-container canvas", timeout=60_000)
            page.wait_for_function("document.querySelector('#scene .js-plotly-plot')"
                                   "._fullLayout !== undefined", timeout=60_000)
            page.wait_for_timeout(1500)
            n_traces = page.evaluate("document.querySelector('#scene .js-plotly-plot')"
                                     ".data.length")
            table = page.inner_text("aside table")
            page.screenshot(path=str(shot))
        finally:
            browser.close()
    assert problems == []
    assert outside == []
    assert n_traces >= 8
    assert "narrowest clearance" in table and "RMS" in table
    img = mpimg.imread(str(shot))[..., :3]
    scene = img[:, : img.shape[1] - 360]  # the 3D view, without the side panel
    # not blank: many distinct colours, the vessel's pink and the wire's clearance colours
    assert len(np.unique((scene * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 500
    reddish = (scene[..., 0] > 0.6) & (scene[..., 1] < 0.75) & (scene[..., 2] < 0.75)
    greenish = (scene[..., 1] > scene[..., 0] + 0.15) & (scene[..., 1] > scene[..., 2] + 0.15)
    assert reddish.mean() > 0.01
    assert greenish.sum() > 200
