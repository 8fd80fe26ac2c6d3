"""The Plots tab: the run's charts (:class:`~ropearm.web.plots.RunPlots`), rebuilt in a
``Charts`` folder for every run shown."""

from __future__ import annotations

from typing import Any

from .plots import RunPlots
from .run import LoadedRun
from .tab import TabHost


class PlotsTab:
    """The charts of the shown run (none before a run is loaded)."""

    def __init__(self, host: TabHost, tab: Any) -> None:
        self.host = host
        self.tab = tab
        self.folder: Any = None
        self.plots: RunPlots | None = None

    def run_loaded(self, run: LoadedRun) -> None:
        """Replace the charts by those of ``run``."""
        self.cleared()
        gui = self.host.client.gui
        with self.tab:
            self.folder = gui.add_folder("Charts")
            with self.folder:
                self.plots = RunPlots(gui, run)

    def cleared(self) -> None:
        """Remove the charts."""
        if self.folder is not None:
            self.folder.remove()
        self.folder, self.plots = None, None

    def update(self, frame: int, force: bool = False) -> None:
        """Inside the session's frame update: the cursor at ``frame`` (the time series
        throttled unless ``force``)."""
        if self.plots is not None:
            self.plots.update(frame, force=force)
