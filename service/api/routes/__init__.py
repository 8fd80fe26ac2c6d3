"""One router per resource: health, simulations, sweeps, plans, analyses, FMUs, presets;
and the routes of the registered job kinds no resource file serves (:mod:`.kinds`)."""

from fastapi import APIRouter

from . import analyses, fmus, health, kinds, plans, presets, simulations, sweeps

ROUTERS = [
    health.router,
    simulations.router,
    sweeps.router,
    plans.router,
    analyses.router,
    fmus.router,
    presets.router,
]
#: the job kinds the resource files serve (``step``: through a simulation's ``dt: "auto"``)
SERVED_KINDS = {"simulation", "sweep", "plan", "modal", "stability", "linearize", "fmu", "step"}


def routers() -> list[APIRouter]:
    """Every router of the app: the resources', then those of the other registered kinds."""
    return [*ROUTERS, *kinds.kind_routers(SERVED_KINDS)]
