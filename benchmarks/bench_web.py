"""Viewer benchmark (issue 7): server-side frame update for the paper preset.

Run: ``python benchmarks/bench_web.py [--json PATH]``. Prints the machine, then for a saved
paper run (Numerical Example 1, 0.1 s at dt = 3e-4 s, every step kept: 31 bodies, 15 ropes,
540 rope divisions, 335 frames):

* the time to load the result and precompute all frames;
* the server-side frame update (scene handles + time slider + readout + plots, in one
  ``atomic()`` block), median and p95 over 600 updates, without a browser (server-scoped
  handles) and with a connected headless Chromium tab (the viewer's own session, paced at
  30 frames per second);
* the update rate the playback ticker holds with that tab playing (target 30 / s).

Target: median <= 10 ms, so that playback holds 30 frames per second. The verdict is on the
update with a browser connected; without playwright, Debian's chromium or the font, that
figure is not measured, the benchmark says so and why, and judges the server-side update
without a browser instead (a lower bound of the real cost: it labels the verdict so).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import json_argument, print_machine, write_json

import ropearm

N_UPDATES = 600
TARGET_MS = 10.0


def stats(ms: list[float]) -> str:
    a = np.asarray(ms)
    return f"median {np.median(a):.2f} ms, p95 {np.percentile(a, 95):.2f} ms, max {a.max():.2f} ms"


def paper_run(folder: Path) -> Path:
    model = ropearm.Model.from_preset("paper")
    res = ropearm.simulate(model, t_end=0.1, dt=3e-4, decimation=1)
    return res.save(folder / "paper_0.1s.npz")


def bench_server_scope(run) -> tuple[list[float], list[float]]:
    import viser
    from ropearm.web.plots import RunPlots
    from ropearm.web.scene import ArmScene

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene, plots = ArmScene(server.scene, run), RunPlots(server.gui, run)
        throttled, forced = [], []
        for out, force in ((throttled, False), (forced, True)):
            for k in range(N_UPDATES):
                i = k % run.n_frames
                t0 = time.perf_counter()
                with server.atomic():
                    scene.show_frame(i)
                    plots.update(i, force=force)
                out.append(1e3 * (time.perf_counter() - t0))
        return throttled, forced
    finally:
        server.stop()


def browser_missing() -> str | None:
    """Why the browser figure cannot be measured here (None: it can)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the Python package playwright is not installed"
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from helpers_browser import CHROMIUM, FONT

    if not Path(CHROMIUM).exists():
        return f"no {CHROMIUM} (Debian package chromium)"
    if not Path(FONT).exists():
        return f"no {FONT} (Debian package fonts-dejavu-core)"
    return None


def bench_browser(path: Path) -> tuple[list[float], float]:
    """Frame updates with a headless Chromium tab connected (see :func:`browser_missing`)."""
    from playwright.sync_api import sync_playwright

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from helpers_browser import launch, wait_for, wait_rendered
    from ropearm.web import start_viewer

    with start_viewer(path, port=0) as handle, sync_playwright() as p:
        browser = launch(p)
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(handle.url)
        page.get_by_role("button", name="Play").wait_for(timeout=60_000)
        wait_rendered(page, ["/arm/links", "/arm/ropes"])
        session = wait_for(
            lambda: next(iter(handle.viewer.sessions.values()), None), 30, "a session"
        )
        wait_for(lambda: session.run is not None, 30, "the run")
        ms = []
        for k in range(N_UPDATES):
            i = k % session.run.n_frames
            t0 = time.perf_counter()
            with session.lock:
                session.clock.seek_frame(i)
                session.show(i)
            ms.append(1e3 * (time.perf_counter() - t0))
            time.sleep(max(0.0, 1 / 30 - (time.perf_counter() - t0)))
        # playback: 0.25x moves at least one frame per tick, so every tick pushes a frame
        count = [0]
        show = session.show

        def counted(frame, force_plots=False):
            count[0] += 1
            show(frame, force_plots)

        session.show = counted
        page.get_by_role("combobox", name="Speed").click()
        page.get_by_role("option", name="0.25x").click()
        page.get_by_role("button", name="Play").click()
        wait_for(lambda: count[0] > 0, 10, "playback")
        c0, t0 = count[0], time.perf_counter()
        time.sleep(5.0)
        rate = (count[0] - c0) / (time.perf_counter() - t0)
        browser.close()
    return ms, rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    json_argument(ap)
    args = ap.parse_args()
    print_machine()
    from ropearm.web.result_files import load_result
    from ropearm.web.run import LoadedRun

    figures: dict = {}
    notes: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        path = paper_run(Path(tmp))
        loads = []
        for _ in range(3):
            t0 = time.perf_counter()
            run = LoadedRun.from_result(load_result(path), path.name)
            loads.append(time.perf_counter() - t0)
        g = run.geometry
        print(
            f"paper run: {g.n_bodies} bodies, {g.n_ropes} ropes, {len(g.segments)} rope "
            f"divisions, {run.n_frames} frames"
        )
        figures["load_precompute_s"] = statistics.median(loads)
        print(f"load + precompute all frames: {figures['load_precompute_s']:.3f} s")
        throttled, forced = bench_server_scope(run)
        figures["update_no_browser_median_ms"] = float(np.median(throttled))
        figures["update_no_browser_p95_ms"] = float(np.percentile(throttled, 95))
        figures["update_no_browser_all_plots_median_ms"] = float(np.median(forced))
        print(f"frame update, no browser, plots throttled (as in playback): {stats(throttled)}")
        print(f"frame update, no browser, every plot every frame: {stats(forced)}")
        missing = browser_missing()
        figures["browser_not_measured_because"] = missing
        if missing is not None:
            note = f"browser figure NOT measured: {missing}"
            print(f"frame update with a headless Chromium tab connected: {note}")
            notes.append(note)
            figures.update(
                update_browser_median_ms=None, update_browser_p95_ms=None, playback_rate_hz=None
            )
            median, judged = figures["update_no_browser_median_ms"], "without a browser"
        else:
            ms, rate = bench_browser(path)
            print(f"frame update, one headless Chromium tab connected: {stats(ms)}")
            print(f"playback updates pushed per second (tick 30 Hz): {rate:.1f}")
            figures["update_browser_median_ms"] = float(np.median(ms))
            figures["update_browser_p95_ms"] = float(np.percentile(ms, 95))
            figures["playback_rate_hz"] = rate
            median, judged = figures["update_browser_median_ms"], "with a browser connected"
    verdict = "meets" if median <= TARGET_MS else "MISSES"
    figures["verdict_on"] = judged
    print(f"target: median <= {TARGET_MS:g} ms, judged {judged} ({verdict} it: {median:.2f} ms)")
    if missing is not None:
        print("  (no browser: the verdict is on the server-side update alone, a lower bound)")
    write_json(args.json, "bench_web", figures, notes)


if __name__ == "__main__":
    main()
