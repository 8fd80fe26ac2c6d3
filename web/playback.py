"""Playback timing: a per-session clock over a run's frames and one shared ticker thread.

Each browser tab (Viser client) owns a :class:`PlaybackClock`, so two tabs play, pause and
scrub independently. One :class:`Ticker` thread per viewer advances every playing clock
at ``TICK_HZ`` (30 frames per second) and stops cleanly (``stop()`` joins it).
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable

import numpy as np

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
TICK_HZ = 30.0
RATE_WINDOW_S = 1.0


class PlaybackClock:
    """Simulated time ``t`` (s) over ``times`` (s, ascending), advanced by wall-clock time
    times ``speed``; ``frame`` is the last frame at or before ``t``. Not thread-safe: the
    owner serialises calls (the session lock)."""

    def __init__(self, times: np.ndarray) -> None:
        self.times = np.asarray(times, dtype=float)
        self.t = float(self.times[0])
        self.frame = 0
        self.playing = False
        self.speed = 1.0
        self.loop = True
        self._marks: collections.deque[tuple[float, float]] = collections.deque()

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    def set_times(self, times: np.ndarray) -> None:
        """New frame times (a partial run that grew): keep the simulated time."""
        self.times = np.asarray(times, dtype=float)
        self.seek_time(self.t)

    def _frame_of(self, t: float) -> int:
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        return min(max(i, 0), self.n_frames - 1)

    def seek_frame(self, i: int) -> None:
        self.frame = min(max(int(i), 0), self.n_frames - 1)
        self.t = float(self.times[self.frame])
        self._marks.clear()

    def seek_time(self, t: float) -> None:
        self.t = min(max(float(t), float(self.times[0])), float(self.times[-1]))
        self.frame = self._frame_of(self.t)
        self._marks.clear()

    def step(self, n: int) -> None:
        """Move ``n`` frames (negative: back) and pause."""
        self.playing = False
        self.seek_frame(self.frame + n)

    def play(self) -> None:
        if self.frame >= self.n_frames - 1 and self.n_frames > 1:
            self.seek_frame(0)  # play from the start after the end
        self.playing = True
        self._marks.clear()

    def pause(self) -> None:
        self.playing = False
        self._marks.clear()

    def advance(self, wall_dt: float, now: float | None = None) -> bool:
        """Advance a playing clock by ``wall_dt`` (s of wall time); True if the frame moved.
        At the end it wraps (``loop``) or stops."""
        if not self.playing or self.n_frames < 2:
            return False
        now = time.monotonic() if now is None else now
        t0, t1 = float(self.times[0]), float(self.times[-1])
        t = self.t + wall_dt * self.speed
        if t > t1:
            if self.loop:
                span = t1 - t0
                t = t0 + ((t - t0) % span if span > 0 else 0.0)
                self._marks.clear()
            else:
                t = t1
                self.playing = False
        self.t = t
        self._marks.append((now, t))
        while len(self._marks) > 2 and now - self._marks[0][0] > RATE_WINDOW_S:
            self._marks.popleft()
        old = self.frame
        self.frame = self._frame_of(t)
        return self.frame != old

    def real_time_rate(self) -> float | None:
        """Simulated seconds per wall-clock second over the last second (None if unknown)."""
        if not self.playing or len(self._marks) < 2:
            return None
        (w0, s0), (w1, s1) = self._marks[0], self._marks[-1]
        return (s1 - s0) / (w1 - w0) if w1 > w0 else None


class Ticker:
    """One background thread calling ``callback(wall_dt)`` at ``hz`` until :meth:`stop`."""

    def __init__(self, callback: Callable[[float], None], hz: float = TICK_HZ) -> None:
        self._callback = callback
        self._period = 1.0 / hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ropearm-web-ticker", daemon=True)

    def start(self) -> Ticker:
        self._thread.start()
        return self

    def _run(self) -> None:
        last = time.monotonic()
        next_tick = last + self._period
        while not self._stop.wait(max(0.0, next_tick - time.monotonic())):
            now = time.monotonic()
            try:
                self._callback(now - last)
            except Exception:  # a failing session must not stop the others
                import traceback

                traceback.print_exc()
            last = now
            next_tick += self._period
            if next_tick < now:  # fell behind (slow update): do not try to catch up
                next_tick = now + self._period

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)
