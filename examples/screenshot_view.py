"""Screenshots of the live view in headless Chromium (Playwright + Debian's chromium).

    python examples/screenshot_view.py [OUT.png]
    python examples/screenshot_view.py --bode [OUT.png]

Starts `famsim view` on a free port in this process, opens it (which starts the run), restarts
the paper case m5_z1 at x0.1 with the load's motion magnified x5, lets it run for a few seconds
of wall time, and saves the page (default: assets/figures/view.png). With ``--bode``: m5_z1
under pi_ff with its pressure a 20 kPa multisine of 1 Hz lines up to 40 Hz, the Bode panel
opened (and the other folders closed) once it has 8 periods to average; saves the panel
(default: assets/figures/view_bode.png).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from famsim.apps.view import LiveView
from famsim.config.paths import scene_path
from famsim.config.scene import Scene, load_scene, with_overrides

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--no-first-run",
        "--disable-sync", "--disable-quic"]


def screenshot(out: Path, case: str = "m5_z1", run_s: float = 8.0, settle_s: float = 15.0) -> Path:
    view = LiveView(load_scene(scene_path("paper_table1.yaml")), case, port=0).start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(f"http://127.0.0.1:{view.port}", timeout=60_000)
            page.wait_for_selector("canvas", timeout=60_000)
            time.sleep(settle_s)  # software WebGL fades the scene in slowly: let it finish
            close = page.locator(".mantine-Notification-closeButton")  # the software-WebGL notice
            if close.count():
                close.first.click(timeout=10_000)
            view.gui.speed.value = "x0.1"  # slow enough to catch the first oscillations
            view.gui.magnify.value = "x5"  # the load's 10-20 mm, drawn 5 times larger
            view.loop.post(view.reset)  # from t = 0 now that the page is drawn
            time.sleep(run_s)
            page.screenshot(path=str(out))
            browser.close()
    finally:
        view.close()
    return out


def screenshot_bode(out: Path, periods: int = 8) -> Path:
    base = load_scene(scene_path("paper_table1.yaml")).case("m5_z1")
    excited = with_overrides(base, controller={"type": "pi_ff"}, sim={"duration": 120.0},
                             pressure={"type": "multisine", "amplitude": 2e4, "f1_hz": 1.0, "f2_hz": 40.0})
    view = LiveView(Scene("paper_table1", (excited,)), port=0).start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
            page = browser.new_page(viewport={"width": 1400, "height": 1300})
            page.goto(f"http://127.0.0.1:{view.port}", timeout=60_000)
            page.wait_for_selector("canvas", timeout=60_000)
            # close the other folders, open the Bode one (forced: not waiting out each fold's animation)
            for folder in ("Run", "View", "Readouts", "Plots", "Bode (run so far)"):
                page.get_by_text(folder, exact=True).click(timeout=30_000, force=True)
                time.sleep(0.5)
            view.loop.post(view.reset)
            while view.source.time > 1.0:  # until the reset is done
                time.sleep(0.1)
            # the lead-in, a period to settle, then the periods to average
            while view.source.time < 2.0 + periods + 0.05:
                time.sleep(0.02)
            view.loop.post(view.pause)
            time.sleep(3.0)  # the panel's next refresh (every 2 s)
            # the innermost element holding the folder's title and its last plot: the folder
            folder = page.locator("div").filter(has_text="Bode (run so far)")
            box = folder.filter(has_text="coherence").last.bounding_box()
            top = 14  # the folder's title sits on its border, above the element
            page.screenshot(path=str(out), clip={"x": box["x"], "y": box["y"] - top, "width": box["width"],
                                                 "height": box["height"] + top})
            browser.close()
    finally:
        view.close()
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    bode = "--bode" in args
    args = [a for a in args if a != "--bode"]
    figures = Path(__file__).resolve().parents[1] / "assets" / "figures"
    target = Path(args[0]) if args else figures / ("view_bode.png" if bode else "view.png")
    print(f"wrote {(screenshot_bode if bode else screenshot)(target)}")
