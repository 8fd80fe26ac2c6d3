"""The ropearm HTTP service (installed as ``ropearm.service``): FastAPI app, job store,
executor. Run it with ``ropearm serve``."""
