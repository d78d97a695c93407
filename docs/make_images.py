"""Regenerate the pictures under docs/images from today's plans (issue 21).

One command (needs chromium and playwright, the test extras)::

    python docs/make_images.py

runs ``plan-tip`` (ica_pcom, the left side) and ``plan-tip --path ica-r_pcom-r`` (the right
side) on the bundled phantom, copies their three PNG figures, and screenshots each
``report.html`` in headless chromium: ``docs/images/report_3d.png`` (the README's, the
default plan), ``docs/images/ica-r_pcom-r_report_3d.png`` and ``docs/images/<path>_*.png``
(the PNG figures).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
IMAGES = REPO / "docs" / "images"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader"]
PATHS = ("ica_pcom", "ica-r_pcom-r")
FIGURES = ("report_vessel_path.png", "report_target_vs_plan.png", "report_segment_errors.png")


def screenshot(report: Path, png: Path, size: tuple[int, int] = (1400, 820)) -> None:
    """report.html as a browser shows it once the 3D scene is drawn."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        try:
            page = browser.new_context(viewport={"width": size[0], "height": size[1]},
                                       offline=True).new_page()
            page.goto(report.as_uri(), wait_until="load")
            page.wait_for_selector("#scene .gl-container canvas", timeout=120_000)
            page.wait_for_timeout(2500)
            page.hover("#scene")  # plotly's toolbar shows: the legend must clear it
            page.wait_for_timeout(500)
            page.screenshot(path=str(png))
        finally:
            browser.close()


def main() -> int:
    if CHROMIUM is None:
        print("make_images: chromium is not installed (apt-get install chromium)",
              file=sys.stderr)
        return 2
    IMAGES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="tipplan_images_") as tmp:
        for path in PATHS:
            out = Path(tmp) / path
            subprocess.run([sys.executable, "-m", "tipplan_cli.main", "--path", path,
                            "--out", str(out)], check=True, cwd=REPO,
                           env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})
            for name in FIGURES:
                shutil.copyfile(out / name, IMAGES / f"{path}_{name.removeprefix('report_')}")
            shot = "report_3d.png" if path == PATHS[0] else f"{path}_report_3d.png"
            screenshot(out / "report.html", IMAGES / shot)
    for png in sorted(IMAGES.glob("*.png")):
        print(png.relative_to(REPO))
    return 0


if __name__ == "__main__":
    sys.exit(main())
