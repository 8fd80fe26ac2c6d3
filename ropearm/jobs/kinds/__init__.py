"""The built-in job kinds, one module each; importing this package registers them
(:mod:`ropearm.jobs.registry`), in this order. The sweep kind follows the kinds a sweep's
base job can be of."""

from . import simulation, modal, stability, fmu, sweep, step, linearize, plan  # noqa: I001

__all__ = ["fmu", "linearize", "modal", "plan", "simulation", "stability", "step", "sweep"]
