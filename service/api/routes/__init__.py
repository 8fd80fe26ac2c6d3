"""One router per resource: health, simulations, sweeps, plans, analyses, FMUs, presets."""

from . import analyses, fmus, health, plans, presets, simulations, sweeps

ROUTERS = [
    health.router,
    simulations.router,
    sweeps.router,
    plans.router,
    analyses.router,
    fmus.router,
    presets.router,
]
