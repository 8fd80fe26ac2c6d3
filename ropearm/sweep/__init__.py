"""Parameter studies (sweeps) on Dask, local by default.

::

    from ropearm.sweep import load_spec, run_sweep

    spec = load_spec({
        "job": {"kind": "modal", "preset": "paper"},
        "parameters": [{"path": "kc_scale", "values": [1, 10]},
                       {"path": "driving_ropes[*].youngs_modulus_pa",
                        "geomspace": [1e10, 1e12, 9]}],
        "figures": ["f_max_hz"],
    })                                   # validated: ModelError naming the field
    result = run_sweep(spec, "out/")     # local Dask cluster; scheduler="tcp://..." or "serial"
    rows = result.rows()                 # also out/table.csv, out/table.parquet

See ``docs/sweeps.md``. Dask, pyarrow and matplotlib come with the ``sweep`` extra; nothing
here imports them until it needs them.
"""

from .runner import SweepResult, prepare, run_sweep, sweep_status
from .spec import FIGURES, JOB_FIELDS, STATUSES, SweepSpec, Task, load_spec
from .study import list_studies, load_study, plot_sweep
from .table import read_table

__all__ = [
    "FIGURES",
    "JOB_FIELDS",
    "STATUSES",
    "SweepResult",
    "SweepSpec",
    "Task",
    "list_studies",
    "load_spec",
    "load_study",
    "plot_sweep",
    "prepare",
    "read_table",
    "run_sweep",
    "sweep_status",
]
