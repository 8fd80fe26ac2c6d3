"""What a tab of the viewer's GUI may use of its session (one browser tab).

Each tab (:mod:`~ropearm.web.playback_tab`, :mod:`~ropearm.web.modes_tab`,
:mod:`~ropearm.web.plots_tab`, :mod:`~ropearm.web.export_tab`, and while a plan is open
:mod:`~ropearm.web.plan_tab`) builds its widgets inside its
own Viser tab and handles their callbacks. It reaches the rest of the page only through
:class:`TabHost` (implemented by :class:`~ropearm.web.session.Session`): never another tab
directly. Callbacks take ``host.lock`` before they touch the run, the scene or the clock.
"""

from __future__ import annotations

import threading
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from .playback import PlaybackClock
    from .run import LoadedRun
    from .scene import ArmScene


class TabHost(Protocol):
    """The session as its tabs see it.

    ``client``: the Viser client of the browser tab (``gui``, ``camera``, ``atomic()``,
    downloads). ``run``, ``scene``, ``clock``: the run shown, its scene handles and this
    tab's playback clock (None before a run is loaded). ``busy``: set while an export
    drives the scene (the ticker leaves the session alone). ``closed``: the browser tab
    has gone. ``naive``: for a plan, its naive replay, drawn beside ``run`` (the plan's
    replay) at the same time; else None.
    """

    client: Any
    lock: threading.RLock
    run: LoadedRun | None
    naive: LoadedRun | None
    scene: ArmScene | None
    clock: PlaybackClock | None
    busy: bool
    closed: bool

    @property
    def following(self) -> bool:
        """Whether the camera follows the tip."""
        ...

    def show(self, frame: int, force_plots: bool = False) -> None:
        """Show frame ``frame`` of the run (scene, timeline, readout, plots, camera)."""
        ...

    def frame_update(self) -> AbstractContextManager[None]:
        """One atomic, timed update of the browser tab (a ``with`` block)."""
        ...

    def pause(self, refresh: bool = False) -> None:
        """Pause the playback (and, with ``refresh``, redraw the frame with every plot)."""
        ...

    def stop_mode(self) -> None:
        """Leave the mode animation, back to the run's current frame."""
        ...

    def set_camera(self, view: str) -> None:
        """Move the camera: ``"Side"``, ``"Top"``, ``"Follow tip"`` or ``"Reset"``."""
        ...

    def set_naive_layout(self, layout: str) -> None:
        """Where a plan's naive arm is drawn (one of :data:`ropearm.web.plan_scene.LAYOUTS`)."""
        ...
