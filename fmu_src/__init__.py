"""C sources of ropearm's FMI wrappers (installed as ``ropearm.fmu_src``; data only)."""
