"""Optional system programs of the test suite (Debian packages), and the CI switch.

A test that needs a system program that a fresh machine may lack (Chromium for the viewer's
browser tests, valgrind for the FMU memory check) calls :func:`require_program`: without the
program the test is skipped with one line naming the Debian package that provides it. CI sets
``ROPEARM_REQUIRE_SYSTEM=1`` (``.ci/run`` does), which turns every such skip into a failure,
so that CI proves those checks ran.
"""

from __future__ import annotations

import os
import shutil

import pytest

STRICT_ENV = "ROPEARM_REQUIRE_SYSTEM"


def strict() -> bool:
    """Whether a missing optional program fails the test instead of skipping it."""
    return os.environ.get(STRICT_ENV, "").strip() not in ("", "0", "false", "no")


def require_program(program: str, package: str, what: str) -> str:
    """The path of ``program`` (a name on PATH or an absolute path); else skip the test with
    one line naming the Debian ``package`` (a failure when :func:`strict`)."""
    path = program if os.path.isabs(program) and os.access(program, os.X_OK) else None
    path = path or shutil.which(program)
    if path is not None:
        return path
    text = f"{what} needs {program}: install the Debian package {package!r}"
    if strict():
        pytest.fail(f"{text}; {STRICT_ENV} is set, so this is a failure, not a skip")
    pytest.skip(text)
