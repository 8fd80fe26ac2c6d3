"""The Plan tab (shown only while a plan is open): the plan against the naive schedule.

* what was planned (goal, duration, IPOPT's verdict) and the replay figures of
  ``plan.json`` side by side (:func:`figures_table`);
* where the naive arm is drawn (:data:`~ropearm.web.plan_scene.LAYOUTS`);
* the platform attitude change (mrad) of both replays and the planner's prediction, and
  the smallest and largest rope tension (N, over every division) of both, against time,
  with the timeline's cursor (:class:`~ropearm.web.plots.TimeSeriesPlot`; plan blue, naive
  magenta like its arm).

The tab is added to the session's tab group when a plan is opened and removed when a run
that is not a plan is.
"""

from __future__ import annotations

import html
import json
import time
from typing import Any

import numpy as np

from .plan_run import PlanRun
from .plan_scene import LAYOUTS, NAIVE_HEX
from .plots import TIME_PLOT_HZ, TimeSeriesPlot
from .tab import TabHost

#: (key in the figures, label, scale, unit) of every row of the figures table
FIGURE_ROWS = (
    ("tip_error_m", "tip error", 1e3, "mm"),
    ("platform_attitude_change_rad", "platform attitude change", 1e3, "mrad"),
    ("residual_vibration_j", "residual vibration", 1e6, "µJ"),
    ("min_tension_n", "min tension", 1.0, "N"),
    ("max_tension_n", "max tension", 1.0, "N"),
)
PLAN_COLOR, NAIVE_COLOR = 0, NAIVE_HEX  # blue (the palette's first), the naive arm's magenta


def _number(value: Any, scale: float) -> str:
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        return "-"
    return f"{value * scale:.4g}"


def figures_table(figures: dict[str, dict[str, float]]) -> str:
    """HTML table of the replay figures (plan, naive and their ratio) of ``plan.json``."""
    plan, naive = figures.get("plan") or {}, figures.get("naive") or {}
    if not plan and not naive:
        return "No replay figures in the plan document."
    rows = []
    for key, label, scale, unit in FIGURE_ROWS:
        a, b = plan.get(key), naive.get(key)
        ratio = "-"
        if isinstance(a, int | float) and isinstance(b, int | float) and b != 0:
            ratio = f"{a / b:.3g}"
        rows.append(
            f"<tr><td>{label} ({unit})</td><td style='text-align:right'>{_number(a, scale)}</td>"
            f"<td style='text-align:right'>{_number(b, scale)}</td>"
            f"<td style='text-align:right'>{ratio}</td></tr>"
        )
    head = (
        "<tr><th style='text-align:left'>at the end</th><th>plan</th><th>naive</th>"
        "<th>plan / naive</th></tr>"
    )
    return f"<table style='width:100%;font-size:0.85em'>{head}{''.join(rows)}</table>"


def plan_summary(plan: PlanRun) -> str:
    """Markdown: the goal, the duration (and settling time) and IPOPT's verdict."""
    doc = plan.document
    goal = json.dumps(doc.get("goal"), separators=(", ", ": ")).replace("`", "'")
    ipopt = doc.get("ipopt") or {}
    replay = doc.get("replay") or {}
    duration = doc.get("duration_s")
    settle = replay.get("settle_s")
    text = f"**{html.escape(plan.label)}**  \ngoal `{goal}`"
    if isinstance(duration, int | float):
        text += f", {duration:g} s" + (
            f" + {settle:g} s settling" if isinstance(settle, int | float) else ""
        )
    if ipopt:
        status = html.escape(str(ipopt.get("status", "?")))
        text += f"  \nIPOPT: {status}"
        if isinstance(ipopt.get("iterations"), int):
            text += f", {ipopt['iterations']} iterations"
        if isinstance(ipopt.get("solve_s"), int | float):
            text += f", {ipopt['solve_s']:.3g} s"
    return text


class PlanTab:
    """The Plan tab's widgets, built for every plan opened (none without a plan)."""

    def __init__(self, host: TabHost, tab_group: Any) -> None:
        self.host = host
        self.group = tab_group
        self.tab: Any = None
        self.folder: Any = None
        self.plots: list[TimeSeriesPlot] = []
        self.layout: Any = None
        self._last_series = 0.0

    def plan_loaded(self, plan: PlanRun, layout: str = LAYOUTS[0]) -> None:
        """Show ``plan`` (replacing the widgets of a plan shown before), its naive arm
        drawn as ``layout``."""
        gui = self.host.client.gui
        if self.tab is None:
            self.tab = self.group.add_tab("Plan", "route")
        if self.folder is not None:
            self.folder.remove()
        with self.tab:
            self.folder = gui.add_folder("Plan and naive schedule")
        with self.folder:
            self.summary = gui.add_markdown(plan_summary(plan))
            self.table = gui.add_html(figures_table(plan.figures))
            self.layout = gui.add_dropdown("Naive arm", LAYOUTS, initial_value=layout)
            self.layout.on_update(lambda _e: self._on_layout())
            gui.add_markdown(
                "Charts: blue the plan's replay, magenta the naive schedule's (in the "
                "scene, the translucent magenta arm)."
            )
            self.plots = [self._attitude_plot(gui, plan), self._tension_plot(gui, plan)]
        self._last_series = 0.0

    @staticmethod
    def _attitude_plot(gui: Any, plan: PlanRun) -> TimeSeriesPlot:
        names = ["plan", "naive"]
        values = [plan.attitude_rad["plan"], plan.attitude_rad["naive"]]
        colors: list[int | str] = [PLAN_COLOR, NAIVE_COLOR]
        dashed = [False, False]
        if plan.predicted_attitude_rad is not None:
            names.append("plan, predicted")
            values.append(plan.predicted_attitude_rad)
            colors.append(PLAN_COLOR)
            dashed.append(True)
        return TimeSeriesPlot(
            gui,
            plan.plan,
            "Platform attitude change",
            "mrad",
            names,
            1e3 * np.stack(values, axis=1),
            dashed=dashed,
            colors=colors,
        )

    @staticmethod
    def _tension_plot(gui: Any, plan: PlanRun) -> TimeSeriesPlot:
        span = plan.tension_span
        return TimeSeriesPlot(
            gui,
            plan.plan,
            "Rope tension, smallest and largest division",
            "N",
            ["plan min", "plan max", "naive min", "naive max"],
            np.concatenate([span["plan"], span["naive"]], axis=1),
            dashed=[True, False, True, False],
            colors=[PLAN_COLOR, PLAN_COLOR, NAIVE_COLOR, NAIVE_COLOR],
        )

    def cleared(self) -> None:
        """No plan is shown: the tab goes."""
        if self.tab is not None:
            self.tab.remove()
        self.tab, self.folder, self.plots, self.layout = None, None, [], None

    def layout_shown(self, layout: str) -> None:
        """The naive arm's layout was set (maybe not from this tab): the dropdown follows."""
        if self.layout is not None and self.layout.value != layout:
            self.layout.value = layout

    def update(self, frame: int, force: bool = False) -> None:
        """Inside the session's frame update: the charts' cursor at ``frame`` (throttled to
        ``TIME_PLOT_HZ`` unless ``force``)."""
        now = time.monotonic()
        if self.plots and (force or now - self._last_series >= 1.0 / TIME_PLOT_HZ):
            self._last_series = now
            for p in self.plots:
                p.update(frame)

    def _on_layout(self) -> None:
        if self.layout is not None:
            self.host.set_naive_layout(str(self.layout.value))
