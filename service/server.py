"""Run the API with uvicorn, and the browser viewer of its jobs beside it:
``ropearm serve [--host 127.0.0.1] [--port 8000] [--viewer-port 8080 | --no-viewer]``.

Binds to 127.0.0.1 unless told otherwise, and refuses a non-loopback address without a
bearer token (``ROPEARM_API_TOKEN``). The viewer stays on 127.0.0.1 whatever address the API
binds, behind the same token (its URL, printed at start, carries it once; see
``ropearm.web.guard``), with Host and Origin checked on every request.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from ropearm.net import is_loopback


def _exit_cleanly(signum: int, frame: object) -> None:
    raise SystemExit(0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ropearm serve", description=__doc__)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8000)
    ap.add_argument("--data-dir", help="jobs and results (default $ROPEARM_DATA_DIR)")
    ap.add_argument("--viewer-port", type=int, default=8080, help="browser viewer (8080)")
    ap.add_argument("--no-viewer", action="store_true", help="the API only")
    args = ap.parse_args(argv)
    if not is_loopback(args.host) and not os.environ.get("ROPEARM_API_TOKEN"):
        print(
            f"ropearm serve: refusing to bind {args.host} without ROPEARM_API_TOKEN",
            file=sys.stderr,
        )
        return 2
    if args.data_dir:
        os.environ["ROPEARM_DATA_DIR"] = args.data_dir
    if not is_loopback(args.host):  # the API answers to the name it is bound to
        names = os.environ.get("ROPEARM_ALLOWED_HOSTS", "")
        os.environ["ROPEARM_ALLOWED_HOSTS"] = ",".join(filter(None, [names, args.host]))
    import uvicorn

    from .app import create_app

    # uvicorn shuts down gracefully on SIGINT / SIGTERM, restores the handlers it found and
    # raises the signal again; with these handlers that ends in a clean exit (status 0) that
    # still runs the viewer's shutdown below
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _exit_cleanly)
    from ropearm.web.address import check_bindable

    try:
        check_bindable(args.host, args.port, ("--host", "--port"))  # before anything binds
        app = create_app()
    except ValueError as exc:  # a setting from the environment, or the address, named
        print(f"ropearm serve: error: {exc}", file=sys.stderr)
        return 2
    viewer = None
    if not args.no_viewer:
        from ropearm.web import start_viewer

        from .viewer_source import viewer_source

        try:
            viewer = start_viewer(
                viewer_source(app.state.store),
                host="127.0.0.1",
                port=args.viewer_port,
                token=app.state.settings.api_token,
            )
        except ValueError as exc:  # names host or port
            print(f"ropearm serve: error: --viewer-{exc}", file=sys.stderr)
            return 2
        print(f"ropearm serve: viewer at {viewer.url}", flush=True)
    print(f"ropearm serve: API at http://{args.host}:{args.port} (docs at /docs)", flush=True)
    try:
        uvicorn.run(app, host=args.host, port=args.port, log_level="warning", access_log=False)
    finally:
        if viewer is not None:
            viewer.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
