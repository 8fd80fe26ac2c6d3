"""A plan's files for the viewer: find them, check them, read them (no Viser here).

A plan (``ropearm plan``, or a plan job of the service) is a directory written by
:func:`ropearm.plan.files.save_outcome`: ``plan.json`` (the plan document: goal, inputs,
prediction, IPOPT status and, under ``replay``, the figures of both replays) and the two
replays on the elastic arm over the same time grid, ``replay_plan.npz`` (the planned
schedule) and ``replay_naive.npz`` (the naive schedule of the same duration), both
:class:`~ropearm.sim.result.SimulationResult` files.

The viewer accepts the directory or its ``plan.json`` (:func:`is_plan_path` tells a plan
from a result file); :func:`load_plan` reads the three files with errors that name the
argument and the path.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ropearm.plan.files import PLAN_FILE, REPLAY_FILES, is_plan_document
from ropearm.sim.result import SimulationResult

from .result_files import check_result_file, load_result

LAYOUT = f"a plan directory holds {PLAN_FILE}, {REPLAY_FILES['plan']} and {REPLAY_FILES['naive']}"


@dataclass(frozen=True)
class PlanReplays:
    """What a plan directory holds for the viewer: the plan document and both replays."""

    path: Path  # the directory
    document: dict[str, Any]
    plan: SimulationResult  # the planned schedule replayed on the elastic arm
    naive: SimulationResult  # the naive schedule, same duration, same time grid

    @property
    def figures(self) -> dict[str, dict[str, float]]:
        """``{"plan": {...}, "naive": {...}}``: the replay figures of the document (empty
        when it has none)."""
        rep = self.document.get("replay") or {}
        return {k: dict(rep.get(k) or {}) for k in REPLAY_FILES}


def is_plan_path(path: str | Path) -> bool:
    """Whether ``path`` names a plan rather than a result file: a directory, or a ``.json``
    file (its ``plan.json``)."""
    p = Path(path)
    return p.is_dir() or p.suffix.lower() == ".json"


def plan_files(path: str | Path, what: str = "PLAN") -> tuple[Path, Path]:
    """(directory, plan document) of a plan given as its directory or its ``plan.json``;
    a :class:`ValueError` naming ``what`` and the path if there is none."""
    p = Path(path)
    if p.is_dir():
        doc = p / PLAN_FILE
        if not doc.is_file():
            raise ValueError(
                f"{what}: {str(p)!r} is not a plan directory (no {PLAN_FILE}; {LAYOUT})"
            )
        return p, doc
    if not p.exists():
        raise ValueError(f"{what}: no such file or directory: {str(p)!r}")
    if not p.is_file():
        raise ValueError(f"{what}: not a file or directory: {str(p)!r}")
    return p.parent, p


def read_document(path: Path, what: str = "PLAN") -> dict[str, Any]:
    """The plan document in ``path`` (JSON of kind ``ropearm-plan``), else a
    :class:`ValueError` naming ``what`` and the path."""
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"{what}: cannot read {str(path)!r}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{what}: {str(path)!r} is not a JSON plan document: {exc}") from None
    if not is_plan_document(doc):
        raise ValueError(
            f"{what}: {str(path)!r} is not a ropearm plan (a plan document has "
            '"kind": "ropearm-plan" and "inputs")'
        )
    return doc


def replay_paths(directory: Path) -> dict[str, Path]:
    """The replay files of a plan directory: ``{"plan": ..., "naive": ...}``."""
    return {k: directory / name for k, name in REPLAY_FILES.items()}


def check_plan(path: str | Path, what: str = "PLAN") -> tuple[Path, dict[str, Any]]:
    """(directory, document) of a plan whose files are all there (the document read, the
    replays checked to be ropearm result files but not read); a :class:`ValueError` naming
    ``what`` and the file at fault otherwise."""
    directory, doc_path = plan_files(path, what)
    doc = read_document(doc_path, what)
    for kind, file in replay_paths(directory).items():
        if not file.exists():
            reason = (
                "the plan was saved without its replays"
                if "replay" not in doc
                else f"missing the {kind} replay"
            )
            raise ValueError(f"{what}: {str(directory)!r}: no {file.name} ({reason}; {LAYOUT})")
        check_result_file(file, what)
    return directory, doc


def load_plan(path: str | Path, what: str = "PLAN") -> PlanReplays:
    """Read a plan (directory or ``plan.json``) with its two replays; every error is a
    :class:`ValueError` naming ``what`` and the file at fault."""
    directory, doc = check_plan(path, what)
    results = {k: load_result(f, what) for k, f in replay_paths(directory).items()}
    return PlanReplays(directory, doc, results["plan"], results["naive"])


def plan_stamp(directory: Path, document: Path | None = None) -> tuple[tuple[int, int], ...] | None:
    """(modification time (ns), size) of a plan's three files (``document``: the plan
    document, by default ``plan.json`` of ``directory``), None while one is missing (a plan
    being written: the document comes first, then the replays)."""
    files = [document or directory / PLAN_FILE, *replay_paths(directory).values()]
    try:
        return tuple((st.st_mtime_ns, st.st_size) for st in (f.stat() for f in files))
    except FileNotFoundError:
        return None
