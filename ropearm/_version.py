"""The version of ropearm and its release date: a leaf module (it imports nothing), so every
module can read them without importing the package's ``__init__`` (which imports most of
them: a cycle). ``ropearm.__version__`` and ``ropearm.SOURCE_DATE`` re-export them."""

__version__ = "0.1.0"

#: the release date of this version (UTC): the generation date of the FMUs it builds
SOURCE_DATE = "2026-12-16T00:00:00Z"
