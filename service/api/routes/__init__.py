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


def routers() -> list[APIRouter]:
    """Every router of the app: the resources', then those of the registered kinds whose
    collection no resource file serves."""
    paths = {route.path for router in ROUTERS for route in router.routes}
    return [*ROUTERS, *kinds.kind_routers(paths)]
