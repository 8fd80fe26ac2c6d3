"""Run the API with uvicorn: ``ropearm serve [--host 127.0.0.1] [--port 8000]``.

Binds to 127.0.0.1 unless told otherwise, and refuses a non-loopback address without a
bearer token (``ROPEARM_API_TOKEN``).
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import sys


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ropearm serve", description=__doc__)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8000)
    ap.add_argument("--data-dir", help="jobs and results (default $ROPEARM_DATA_DIR)")
    args = ap.parse_args(argv)
    if not is_loopback(args.host) and not os.environ.get("ROPEARM_API_TOKEN"):
        print(
            f"ropearm serve: refusing to bind {args.host} without ROPEARM_API_TOKEN",
            file=sys.stderr,
        )
        return 2
    if args.data_dir:
        os.environ["ROPEARM_DATA_DIR"] = args.data_dir
    import uvicorn

    from .app import create_app

    uvicorn.run(create_app(), host=args.host, port=args.port, log_level="warning")
    return 0


if __name__ == "__main__":
    sys.exit(main())
