"""``ropearm view RESULT.npz`` or ``ropearm view PLAN_DIR``: serve the viewer for a saved
run or a plan, or export it.

A plan (its directory, or its ``plan.json``: :func:`~ropearm.web.plan_files.is_plan_path`)
is shown as two arms, the plan's replay and the naive schedule's, on one timeline, with the
Plan tab; its exports show the plan's replay with the naive arm as a translucent magenta
ghost.

Exit status: 0 on success and after SIGTERM / SIGINT (the server stops cleanly), 2 for a
bad argument (the message names it), 1 if an export fails.

Order: every option is checked, then the result file is read, then (when serving) the
address is tried, and only then are files written and the server started; so a bad
argument is reported as such whether or not the port is free, and a busy port is reported
before any export is written.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from pathlib import Path

from ropearm.net import is_loopback

from .address import check_bindable, check_host, check_port

EPILOG = """\
RUN is a result file (RESULT.npz, from `simulate --out`) or a plan (PLAN_DIR, the directory
`ropearm plan` writes, or its plan.json): a plan shows two arms, the plan's replay and the
naive schedule's (translucent magenta), on one timeline, with a Plan tab comparing them.

With --export-html / --export-png / --export-gif the files are written and the command
exits (add --serve to serve afterwards). The HTML file is a standalone playback (no
network needed); PNG and GIF are rendered with matplotlib, without a browser. A plan's
exports show the plan's replay with the naive arm as a ghost.
"""


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="ropearm view",
        description="Browser viewer of a saved run or plan: 3D playback, mode shapes, plots.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "result",
        metavar="RUN",
        help="a result saved by `simulate --out` (RESULT.npz), or a plan: PLAN_DIR or its "
        "plan.json",
    )
    ap.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    ap.add_argument("--port", type=int, default=8080, help="port (default 8080; 0: any free)")
    ap.add_argument("--export-html", metavar="FILE.html", help="write a standalone playback")
    ap.add_argument("--export-png", metavar="FILE.png", help="write a PNG of one frame")
    ap.add_argument("--export-gif", metavar="FILE.gif", help="write an animated GIF")
    ap.add_argument("--time", type=float, help="simulated time (s) of the PNG (default: end)")
    ap.add_argument("--fps", type=float, help="frames per second (HTML 30, GIF 15)")
    ap.add_argument("--speed", type=float, default=1.0, help="playback speed (x real time)")
    ap.add_argument("--size", default="960x720", help="PNG / GIF size WIDTHxHEIGHT (pixels)")
    ap.add_argument("--serve", action="store_true", help="serve after exporting")
    return ap


class ArgumentError(ValueError):
    """A bad command-line argument (the message starts with its name)."""


def _check_out(path: str | None, what: str, suffix: str) -> Path | None:
    from .export import check_out_path

    if path is None:
        return None
    if Path(path).suffix.lower() != suffix:
        raise ArgumentError(f"{what}: must end in {suffix}, got {path!r}")
    try:
        return check_out_path(path, what)
    except ValueError as exc:
        raise ArgumentError(str(exc)) from None


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ArgumentError(
            f"--size: must be WIDTHxHEIGHT, for example 960x720, got {text!r}"
        ) from None
    if not (64 <= w <= 4096 and 64 <= h <= 4096):
        raise ArgumentError(f"--size: width and height must be in [64, 4096], got {text!r}")
    return w, h


def _check_args(args: argparse.Namespace) -> None:
    """Check every option's value (no file is read, nothing is bound or looked up)."""
    check_port(args.port, "--port")
    check_host(args.host, "--host")
    if args.time is not None and not math.isfinite(args.time):
        raise ArgumentError(f"--time: must be a finite time in s, got {args.time:g}")
    if args.fps is not None and not 0.5 <= args.fps <= 120:
        raise ArgumentError(f"--fps: must be in [0.5, 120], got {args.fps:g}")
    if not 0.01 <= args.speed <= 100:
        raise ArgumentError(f"--speed: must be in [0.01, 100], got {args.speed:g}")
    args.export_html = _check_out(args.export_html, "--export-html", ".html")
    args.export_png = _check_out(args.export_png, "--export-png", ".png")
    args.export_gif = _check_out(args.export_gif, "--export-gif", ".gif")
    args.size = _size(args.size)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ropearm view`` (and ``python -m ropearm.web``)."""
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        stop.set()

    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:  # before the slow imports, so an early signal still exits cleanly
        old = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        return _main(argv, stop)
    finally:
        if main_thread:
            for s, h in old.items():
                signal.signal(s, h)


def _main(argv: list[str] | None, stop: threading.Event) -> int:
    args = parser().parse_args(argv)
    err = sys.stderr
    try:
        _check_args(args)
        from .plan_files import is_plan_path, load_plan
        from .result_files import load_result
        from .sources import FileSource, PlanSource

        is_plan = is_plan_path(args.result)
        loaded = load_plan(args.result, "PLAN") if is_plan else load_result(args.result, "RESULT")
    except ValueError as exc:
        print(f"ropearm view: error: {exc}", file=err)
        return 2
    exports = [args.export_html, args.export_png, args.export_gif]
    serve = args.serve or all(e is None for e in exports)
    if serve:
        try:  # before any export: a busy port must not cost a written file
            check_bindable(args.host, args.port, ("--host", "--port"))
        except ValueError as exc:
            print(f"ropearm view: error: {exc}", file=err)
            return 2
    if stop.is_set():
        return 0
    if any(e is not None for e in exports):
        from .export import export_gif, export_html, export_png
        from .run import LoadedRun

        try:
            ghost = None
            if is_plan:  # the plan's replay, the naive one as its ghost
                name = loaded.path.resolve().name
                run = LoadedRun.from_result(loaded.plan, label=f"{name} (plan replay)")
                ghost = LoadedRun.from_result(loaded.naive, label=f"{name} (naive replay)")
            else:
                run = LoadedRun.from_result(loaded, label=Path(args.result).name)
            if args.export_html is not None:
                export_html(
                    run, args.export_html, fps=args.fps or 30.0, speed=args.speed, ghost=ghost
                )
                print(f"ropearm view: wrote {args.export_html}")
            if args.export_png is not None:
                export_png(run, args.export_png, t=args.time, size=args.size, ghost=ghost)
                print(f"ropearm view: wrote {args.export_png}")
            if args.export_gif is not None:
                export_gif(
                    run,
                    args.export_gif,
                    fps=args.fps or 15.0,
                    speed=args.speed,
                    size=args.size,
                    ghost=ghost,
                )
                print(f"ropearm view: wrote {args.export_gif}")
        except ImportError as exc:
            print(f"ropearm view: error: the export needs {exc.name} (pip install it)", file=err)
            return 1
        except (OSError, ValueError) as exc:
            print(f"ropearm view: error: export failed: {exc}", file=err)
            return 1
        if not serve:
            return 0
    from .app import start_viewer

    try:
        if not is_loopback(args.host):
            print(
                f"ropearm view: warning: binding {args.host}: the viewer has no "
                "authentication; anyone who can reach this address can see the run",
                file=err,
            )
        source = PlanSource(args.result) if is_plan else FileSource(args.result)
        handle = start_viewer(source, host=args.host, port=args.port)
    except (OSError, ValueError) as exc:
        print(f"ropearm view: error: {exc}", file=err)
        return 2
    try:
        what = f"plan {source.path.name}" if is_plan else Path(args.result).name
        print(f"ropearm view: {what} at {handle.url} (Ctrl+C to stop)", flush=True)
        while not stop.wait(0.5):
            pass
    finally:
        handle.stop()
    print("ropearm view: stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
