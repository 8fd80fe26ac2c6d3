"""One router per resource: health, simulations, sweeps, analyses, FMUs, presets."""

from . import analyses, fmus, health, presets, simulations, sweeps

ROUTERS = [
    health.router,
    simulations.router,
    sweeps.router,
    analyses.router,
    fmus.router,
    presets.router,
]
