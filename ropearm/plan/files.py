"""The files of a plan (one layout for the CLI, the service and the viewer).

``save_outcome(outcome, directory)`` writes, each atomically:

* ``plan.json``: the plan document (:meth:`Plan.to_dict`: ``inputs``, ``predicted``,
  ``ipopt``), with the replay figures under ``replay`` when there is a replay;
* ``replay_plan.npz`` / ``replay_naive.npz``: the two replays
  (:class:`~ropearm.sim.result.SimulationResult`, as simulations save them);
* ``fmu_inputs.csv``: the schedule as an input file for an FMU importer: a ``time``
  column and one ``rope[r].l_drive`` column per motor (the FMU's input names), the
  format ``fmpy simulate --input-file`` reads;
* ``fmu_start_values.json``: the FMU's initial-state parameters (``x0.*``) of the straight
  arm at rest, where every plan starts (an FMU starts from Numerical Example 1 unless
  told otherwise).

``plan_inputs(document)`` gives the ``inputs`` of a plan document, so that a plan file is
accepted wherever inputs are (``ropearm simulate --inputs plan.json``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write
from ..sim.result import json_safe

PLAN_KIND = "ropearm-plan"
PLAN_FILE = "plan.json"
REPLAY_FILES = {"plan": "replay_plan.npz", "naive": "replay_naive.npz"}
FMU_INPUTS_FILE = "fmu_inputs.csv"
FMU_START_FILE = "fmu_start_values.json"


def plan_document(outcome) -> dict[str, Any]:
    """The JSON document of a plan job's value (a :class:`ropearm.jobs.PlanOutcome`)."""
    doc = outcome.plan.to_dict()
    if outcome.replay is not None:
        doc["replay"] = outcome.replay.to_dict()
    return json_safe(doc)


def fmu_input_table(plan) -> tuple[list[str], np.ndarray]:
    """Column names and rows (time s, reel-in m per motor) of the FMU input file."""
    drive = plan.schedule.drive
    names = ["time", *[f"rope[{r}].l_drive" for r in range(len(drive))]]
    times = np.asarray(drive[0].times_s)
    rows = np.column_stack([times, *[np.asarray(s.values) for s in drive]])
    return names, rows


def write_fmu_inputs(plan, path: str | Path) -> Path:
    names, rows = fmu_input_table(plan)

    def write(tmp: str) -> None:
        with open(tmp, "w") as fh:
            fh.write(",".join(names) + "\n")
            for row in rows:
                fh.write(",".join(f"{v:.17g}" for v in row) + "\n")

    return atomic_write(path, write)


def fmu_start_values(description) -> dict[str, float]:
    """``x0.<block>[i]`` start values of the elastic FMU for the straight arm at rest."""
    from ..dynamics.layout import state_layout
    from ..dynamics.topology import Topology
    from ..sim.state import state_vector

    top = Topology.of(description)
    x = state_vector(top, description, {})
    out = {}
    for block, (k, shape) in state_layout(top).offsets().items():
        for i in range(int(np.prod(shape))):
            out[f"x0.{block}[{i}]"] = float(x[k + i])
    return out


def save_outcome(outcome, directory: str | Path, plan_name: str = PLAN_FILE) -> dict[str, Path]:
    """Write the files of a plan job's value into ``directory`` (module docstring; the plan
    document under ``plan_name``)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    doc = plan_document(outcome)
    paths = {
        "plan": atomic_write(
            directory / plan_name, lambda tmp: Path(tmp).write_text(json.dumps(doc, indent=1))
        ),
        "fmu_inputs": write_fmu_inputs(outcome.plan, directory / FMU_INPUTS_FILE),
    }
    if outcome.plan.description is not None:
        start = fmu_start_values(outcome.plan.description)
        paths["fmu_start_values"] = atomic_write(
            directory / FMU_START_FILE, lambda tmp: Path(tmp).write_text(json.dumps(start))
        )
    if outcome.replay is not None:
        paths["replay_plan"] = outcome.replay.plan.save(directory / REPLAY_FILES["plan"])
        paths["replay_naive"] = outcome.replay.naive.save(directory / REPLAY_FILES["naive"])
    return paths


def is_plan_document(doc: Any) -> bool:
    return isinstance(doc, dict) and doc.get("kind") == PLAN_KIND and "inputs" in doc


def plan_inputs(doc: Any) -> Any:
    """The ``inputs`` of a plan document; anything else is returned as it is."""
    return doc["inputs"] if is_plan_document(doc) else doc
