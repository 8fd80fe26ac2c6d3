"""A small terminal progress bar (stderr), silent when stderr is not a terminal."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """``bar(fraction, text)`` redraws; ``close()`` ends the line."""

    def __init__(self, label: str, enabled: bool | None = None, width: int = 30) -> None:
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.width = width
        self.t0 = time.perf_counter()
        self._last = -1.0
        self._open = False

    def __call__(self, fraction: float, text: str = "") -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if fraction < 1.0 and now - self._last < 0.1:
            return
        self._last = now
        fraction = min(max(fraction, 0.0), 1.0)
        fill = round(self.width * fraction)
        elapsed = now - self.t0
        eta = elapsed / fraction - elapsed if fraction > 0 else float("nan")
        bar = "#" * fill + "-" * (self.width - fill)
        sys.stderr.write(
            f"\r{self.label} [{bar}] {100 * fraction:5.1f}% {text} "
            f"{elapsed:6.1f}s elapsed, eta {eta:5.1f}s  "
        )
        sys.stderr.flush()
        self._open = True

    def close(self) -> None:
        if self.enabled and self._open:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self._open = False
