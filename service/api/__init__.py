"""The HTTP API's routers, one file per resource (``routes/``), and what they share."""
