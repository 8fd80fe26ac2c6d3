"""Viser's console output (it prints through ``rich``), silenced where the viewer prints its
own lines."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


@contextlib.contextmanager
def quiet(on: bool = True) -> Iterator[None]:
    """Silence ``rich``'s global console (Viser's URL panel, "Server stopped") inside the
    block when ``on``; an already quiet console stays quiet."""
    import rich

    console = rich.get_console()
    old = console.quiet
    console.quiet = on or old
    try:
        yield
    finally:
        console.quiet = old
