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


def test_report_legend_clears_the_toolbar_and_the_page_has_no_blank_band(phantom_outputs):
    sync_playwright = _browser()
    _, out = phantom_outputs
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        try:
            for width, height in ((1400, 820), (1024, 700)):
                page = browser.new_context(viewport={"width": width, "height": height},
                                           offline=True).new_page()
                page.goto((out / "report.html").as_uri(), wait_until="load")
                page.wait_for_selector("#scene .gl-container canvas", timeout=60_000)
                page.hover("#scene")  # plotly shows its toolbar on hover
                page.wait_for_timeout(500)
                rects = page.evaluate("""() => {
                    const r = s => { const e = document.querySelector(s);
                        if (!e) return null; const b = e.getBoundingClientRect();
                        return [b.left, b.top, b.right, b.bottom]; };
                    return {bar: r('#scene .modebar'), legend: r('#scene .legend'),
                            scene: r('#scene'), plot: r('#scene .js-plotly-plot'),
                            doc: [document.documentElement.scrollWidth,
                                  document.documentElement.scrollHeight]};
                }""")
                bar, legend = rects["bar"], rects["legend"]
                assert bar is not None and legend is not None
                apart = (legend[0] >= bar[2] or legend[2] <= bar[0] or legend[1] >= bar[3]
                         or legend[3] <= bar[1])
                assert apart, rects
                # the plot fills its panel: no blank band below or beside it, no scroll
                scene, plot = rects["scene"], rects["plot"]
                assert abs(plot[3] - scene[3]) <= 2 and abs(plot[2] - scene[2]) <= 2, rects
                assert rects["doc"] == [width, height], rects
        finally:
            browser.close()
