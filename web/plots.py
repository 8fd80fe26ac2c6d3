"""uPlot charts of a run (Viser's built-in uPlot; no plotting package needed).

* rope tension at the motor (first division) against time, a series per rope (toggled by
  the rope checkboxes);
* tension along one rope at the current time: the capstan profile, against the arc length
  from the motor (m, at t0);
* conservation errors: relative drift from t0 of the total energy and of both momenta;
* group bending: total bending (alpha, beta) of every group (deg) against time;
* with obstacles: the least clearance (mm) and the largest contact force (N) against time.

The time-series charts carry a vertical cursor at the current time: three samples at the
cursor time are inserted into the x data, and a cursor series on its own fixed scale [0, 1]
is below the chart everywhere but at the middle one, where it is above it (the plot area
clips the rest), so the chart follows the timeline without client code. (NaN cannot mark
gaps: uPlot's autoscaling fails on NaN and the chart goes blank.) Their
data (at most ``PLOT_POINTS`` samples per series) is re-sent at most ``TIME_PLOT_HZ`` times per
second while playing, and at once when paused or scrubbed; the profile is sent every frame.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .run import LoadedRun

TIME_PLOT_HZ = 10.0
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173",
)  # fmt: skip
CURSOR = {
    "label": "now",
    "stroke": "#222222",
    "width": 1.5,
    "points": {"show": False},
    "scale": "cursor",
}
CURSOR_SCALE = {"auto": False, "range": (0.0, 1.0)}


def _series(label: str, k: int | str, show: bool = True, dash: bool = False) -> dict[str, Any]:
    """A uPlot series of colour ``PALETTE[k]`` (wrapping; or ``k`` itself, a CSS colour),
    dashed or solid."""
    s: dict[str, Any] = {
        "label": label,
        "stroke": k if isinstance(k, str) else PALETTE[k % len(PALETTE)],
        "width": 1.5,
        "show": show,
        "points": {"show": False},
    }
    if dash:
        s["dash"] = (6.0, 3.0)
    return s


class TimeSeriesPlot:
    """A uPlot chart of series against time with a cursor at the current time."""

    def __init__(
        self,
        gui: Any,
        run: LoadedRun,
        title: str,
        y_label: str,
        names: list[str],
        values: np.ndarray,  # (F, K)
        *,
        dashed: list[bool] | None = None,
        shown: list[bool] | None = None,
        colors: list[int | str] | None = None,
    ) -> None:
        """``colors``: the palette index (or CSS colour) of every series (default: 0, 1,
        2, ...)."""
        self.idx = run.plot_indices()
        self.x = run.times[self.idx]
        self.y = np.asarray(values, dtype=float)[self.idx]
        self.times = run.times
        self.full = np.asarray(values, dtype=float)
        dashed = dashed or [False] * len(names)
        self.shown = list(shown) if shown is not None else [True] * len(names)
        colors = list(colors) if colors is not None else list(range(len(names)))
        self.series = [
            {"label": "t (s)"},
            *(
                _series(n, k, s, d)
                for n, s, d, k in zip(names, self.shown, dashed, colors, strict=True)
            ),
            CURSOR,
        ]
        self.handle = gui.add_uplot(
            data=self._data(0),
            series=tuple(self.series),
            title=title,
            axes=({"label": "t (s)"}, {"label": y_label}),
            scales={"x": {"time": False}, "cursor": CURSOR_SCALE},
            legend={"show": True, "live": False},
            cursor={"show": True, "drag": {"x": True, "y": False}},
            aspect=1.5,
        )
        self.frame = 0

    def _data(self, frame: int) -> tuple[np.ndarray, ...]:
        t = float(self.times[frame])
        k = int(np.searchsorted(self.x, t, side="right"))
        x = np.insert(self.x, k, [t, t, t])
        here = np.nan_to_num(self.full[frame])
        y = np.insert(np.nan_to_num(self.y), k, [here, here, here], axis=0)
        cur = np.full(x.shape, -10.0)
        cur[k + 1] = 10.0
        return (x, *y.T, cur)

    def update(self, frame: int) -> None:
        self.frame = frame
        self.handle.data = self._data(frame)

    def set_shown(self, shown: list[bool]) -> None:
        self.shown = list(shown)
        self.series = [
            self.series[0],
            *({**s, "show": bool(v)} for s, v in zip(self.series[1:-1], shown, strict=True)),
            self.series[-1],
        ]
        self.handle.series = tuple(self.series)
        self.update(self.frame)


class ProfilePlot:
    """Tension along one rope (N) against the arc length from the motor (m) at one frame."""

    def __init__(self, gui: Any, run: LoadedRun, rope: int = 0) -> None:
        self.run = run
        self.rope = rope
        lo, hi = run.tension_range
        pad = 0.05 * (hi - lo)
        self.handle = gui.add_uplot(
            data=self._data(0),
            series=({"label": "s (m)"}, _series("tension (N)", 0)),
            title="Tension along the rope (capstan profile)",
            axes=({"label": "arc length from the motor (m)"}, {"label": "N"}),
            scales={"x": {"time": False}, "y": {"auto": False, "range": (lo - pad, hi + pad)}},
            legend={"show": False},
            aspect=1.5,
        )
        self.frame = 0

    def _data(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        geom = self.run.geometry
        if geom.n_ropes == 0:
            return np.zeros(2), np.zeros(2)
        s = self.run.division_s[self.rope]
        tension = self.run.tension[frame, geom.rope_divisions(self.rope)]
        return np.asarray(s, dtype=float), np.asarray(tension, dtype=float)

    def update(self, frame: int) -> None:
        self.frame = frame
        self.handle.data = self._data(frame)

    def set_rope(self, rope: int) -> None:
        self.rope = rope
        self.update(self.frame)


class RunPlots:
    """Every chart of the Plots tab for one run, created inside the current GUI container."""

    def __init__(self, gui: Any, run: LoadedRun) -> None:
        self.run = run
        geom = run.geometry
        names = list(geom.rope_names)
        self._bulk = False
        self.rope_boxes = []
        with gui.add_folder("Ropes shown", expand_by_default=False):
            for name in names:
                box = gui.add_checkbox(name, initial_value=True)
                box.on_update(lambda _e: self._ropes_changed())
                self.rope_boxes.append(box)
            all_none = gui.add_button_group("Select", ("all", "none"))
            all_none.on_click(lambda e: self._set_all(e.target.value == "all"))
        self.motor = TimeSeriesPlot(
            gui, run, "Rope tension at the motor", "N", names, run.motor_tension
        )
        self.rope_choice = gui.add_dropdown(
            "Profile rope", tuple(names) or ("-",), initial_value=names[0] if names else "-"
        )
        self.profile = ProfilePlot(gui, run)
        self.rope_choice.on_update(lambda _e: self._rope_changed())
        cons = run.conservation
        self.conservation = TimeSeriesPlot(
            gui,
            run,
            "Conservation errors (relative drift from t0)",
            "relative error",
            list(cons),
            np.stack(list(cons.values()), axis=1),
        )
        g = geom.group_sizes
        bend_names = [f"group {i} {ax}" for i in range(len(g)) for ax in ("alpha", "beta")]
        self.bending = TimeSeriesPlot(
            gui,
            run,
            "Group bending",
            "deg",
            bend_names,
            run.bending_deg.reshape(run.n_frames, -1),
            dashed=[ax == "beta" for _ in g for ax in ("alpha", "beta")],
        )
        self.contact = None
        if run.contact is not None:
            c = run.contact
            self.contact = TimeSeriesPlot(
                gui,
                run,
                "Least clearance to the obstacles (mm) and largest contact force (N)",
                "mm, N",
                ["least clearance (mm)", "largest contact force (N)"],
                np.stack([1e3 * c.min_clearance, c.max_force], axis=1),
                dashed=[False, True],
            )
        self.command = None
        if run.drive_command is not None:
            self.command = TimeSeriesPlot(
                gui,
                run,
                "Commanded drive of every motor"
                + (" (feedback law)" if run.bending_target_deg is not None else ""),
                run.drive_unit,
                names,
                run.drive_command,
            )
        self.target_md = None
        if run.bending_target_deg is not None:
            t = run.bending_target_deg
            self.target_md = gui.add_markdown(
                "Bending target of the feedback law (deg): "
                + ", ".join(f"group {i} ({a:.3g}, {b:.3g})" for i, (a, b) in enumerate(t))
            )
        self._last_series = 0.0
        self._pending = False

    def _ropes_changed(self) -> None:
        if not self._bulk:
            self.motor.set_shown([b.value for b in self.rope_boxes])

    def _set_all(self, on: bool) -> None:
        self._bulk = True
        try:
            for b in self.rope_boxes:
                b.value = on  # a server-side assignment runs the callbacks: held off here
        finally:
            self._bulk = False
        self._ropes_changed()

    def _rope_changed(self) -> None:
        names = list(self.run.geometry.rope_names)
        if self.rope_choice.value in names:
            self.profile.set_rope(names.index(self.rope_choice.value))

    def update(self, frame: int, force: bool = False) -> None:
        """Follow the timeline: the profile always, the time series throttled."""
        self.profile.update(frame)
        now = time.monotonic()
        if force or now - self._last_series >= 1.0 / TIME_PLOT_HZ:
            self._last_series = now
            for p in (self.motor, self.conservation, self.bending, self.contact, self.command):
                if p is not None:
                    p.update(frame)
            self._pending = False
        else:
            self._pending = True
