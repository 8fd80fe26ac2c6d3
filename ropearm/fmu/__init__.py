"""FMI 2.0 / 3.0 co-simulation units built from the generated dynamics (see build.py)."""

from .build import build_fmu, default_internal_step

__all__ = ["build_fmu", "default_internal_step"]
