"""Viewer benchmark (issue 7): server-side frame update for the paper preset.

Run: ``python benchmarks/bench_web.py``. Prints the machine, then for a saved paper run
(Numerical Example 1, 0.1 s at dt = 3e-4 s, every step kept: 31 bodies, 15 ropes, 540
rope divisions, 335 frames):

* the time to load the result and precompute all frames;
* the server-side frame update (scene handles + time slider + readout + plots, in one
  ``atomic()`` block), median and p95 over 600 updates, without a browser (server-scoped
  handles) and with a connected headless Chromium tab (the viewer's own session, paced at
  30 frames per second);
* the update rate the playback ticker holds with that tab playing (target 30 / s).

Target: median <= 10 ms, so that playback holds 30 frames per second.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import print_machine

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


def bench_browser(path: Path) -> tuple[list[float], float] | None:
    """Frame updates with a headless Chromium tab connected; None without playwright,
    Debian's chromium or the DejaVu font (packages ``chromium``, ``fonts-dejavu-core``)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from helpers_browser import CHROMIUM, FONT, launch, wait_for, wait_rendered
    from ropearm.web import start_viewer

    if not (Path(CHROMIUM).exists() and Path(FONT).exists()):
        return None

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
    print_machine()
    from ropearm.web.run import LoadedRun
    from ropearm.web.sources import load_result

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
        print(f"load + precompute all frames: {statistics.median(loads):.3f} s")
        throttled, forced = bench_server_scope(run)
        print(f"frame update, no browser, plots throttled (as in playback): {stats(throttled)}")
        print(f"frame update, no browser, every plot every frame: {stats(forced)}")
        with_browser = bench_browser(path)
        if with_browser is None:
            print(
                "frame update with a browser: skipped (no playwright, /usr/bin/chromium or "
                "fonts-dejavu-core)"
            )
            median = float(np.median(throttled))
        else:
            ms, rate = with_browser
            print(f"frame update, one headless Chromium tab connected: {stats(ms)}")
            print(f"playback updates pushed per second (tick 30 Hz): {rate:.1f}")
            median = float(np.median(ms))
    verdict = "meets" if median <= TARGET_MS else "MISSES"
    print(f"target: median <= {TARGET_MS:g} ms ({verdict} it: {median:.2f} ms)")


if __name__ == "__main__":
    main()
