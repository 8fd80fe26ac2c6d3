"""The results of a sweep: the journal (JSON lines, appended as tasks finish) and the table.

``journal.jsonl`` gets one line per finished task, flushed and fsync'd as rows arrive, so an
interrupted sweep loses at most the tasks that were running; a torn last line (the process
died while writing it) is ignored and cut off before the next append. The table (``table.csv``,
and ``table.parquet`` when pyarrow is importable) has one row per task of the sweep in the
sweep's order, done or not (``status = pending``), and is written under a temporary name and
renamed.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ..fileio import atomic_write
from ..sim.result import json_safe

JOURNAL = "journal.jsonl"
TABLE_CSV = "table.csv"
TABLE_PARQUET = "table.parquet"
SPEC = "spec.json"
SUMMARY = "summary.json"


class Journal:
    """Append-only JSON-lines file of finished rows (last row of a task id wins)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fh = None

    def read(self) -> dict[str, dict]:
        """task_id -> its last complete row; a torn last line is skipped."""
        rows: dict[str, dict] = {}
        if not self.path.is_file():
            return rows
        with open(self.path, "rb") as fh:
            for line in fh:
                if not line.endswith(b"\n"):
                    break  # torn by a crash while writing
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if isinstance(row, dict) and "task_id" in row:
                    rows[row["task_id"]] = row
        return rows

    def lines(self) -> int:
        """Complete lines in the journal (rows written, counting re-runs)."""
        if not self.path.is_file():
            return 0
        with open(self.path, "rb") as fh:
            return sum(1 for line in fh if line.endswith(b"\n"))

    def open(self) -> None:
        """Open for appending, first cutting off a torn last line."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.is_file():
            data = self.path.read_bytes()
            if data and not data.endswith(b"\n"):
                keep = data.rfind(b"\n") + 1
                with open(self.path, "r+b") as fh:
                    fh.truncate(keep)
        self._fh = open(self.path, "ab")  # noqa: SIM115 (held open for the run)

    def append(self, rows: Iterable[dict]) -> None:
        """Write rows, flush and fsync (one fsync per call)."""
        assert self._fh is not None, "journal not open"
        data = b"".join(
            json.dumps(json_safe(r), separators=(",", ":")).encode() + b"\n" for r in rows
        )
        if data:
            self._fh.write(data)
            self._fh.flush()
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def flat_row(row: dict, parameters: Sequence[str], figures: Sequence[str]) -> dict:
    """A journal row as one flat table row (columns of :attr:`SweepSpec.columns`)."""
    out = {"task_id": row["task_id"], "index": row["index"]}
    for p in parameters:
        out[p] = row["params"].get(p)
    for f in figures:
        out[f] = row.get("figures", {}).get(f)
    for k in ("status", "error", "attempts", "wall_s", "worker"):
        out[k] = row.get(k)
    return out


def table_rows(spec, done: dict[str, dict]) -> list[dict]:
    """One flat row per task of ``spec``, in order; tasks not in ``done`` are pending."""
    names, figs = spec.parameter_names, list(spec.figures)
    rows = []
    for t in spec.tasks:
        row = done.get(t.task_id)
        if row is None:
            row = {
                "task_id": t.task_id,
                "index": t.index,
                "params": t.params,
                "figures": {},
                "status": "pending",
                "error": "",
                "attempts": 0,
                "wall_s": None,
                "worker": "",
            }
        else:
            row = {**row, "index": t.index}
        rows.append(flat_row(row, names, figs))
    return rows


def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def write_csv(path: str | Path, columns: Sequence[str], rows: Sequence[dict]) -> Path:
    """CSV with a header; floats exact (repr), missing values empty, booleans true/false."""

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(columns)
            for r in rows:
                w.writerow([_csv_value(r.get(c)) for c in columns])

    return atomic_write(path, write)


def have_pyarrow() -> bool:
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def write_parquet(
    path: str | Path, columns: Sequence[str], types: dict[str, str], rows: Sequence[dict]
) -> Path:
    """Parquet with typed columns (string, int64, float64, bool; missing values null)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = {"str": pa.string(), "int": pa.int64(), "float": pa.float64(), "bool": pa.bool_()}
    arrays = []
    for c in columns:
        kind = types[c]
        vals = [r.get(c) for r in rows]
        if kind == "float":
            vals = [None if v is None else float(v) for v in vals]
        arrays.append(pa.array(vals, type=arrow[kind]))
    table = pa.Table.from_arrays(arrays, names=list(columns))

    return atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def read_table(path: str | Path) -> list[dict]:
    """The rows of a sweep table (``table.csv`` or ``table.parquet``, or the sweep's output
    directory), typed by the column types recorded in ``spec.json`` beside it."""
    path = Path(path)
    if path.is_dir():
        path = path / (TABLE_PARQUET if (path / TABLE_PARQUET).is_file() else TABLE_CSV)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    types = json.loads((path.parent / SPEC).read_text()).get("column_types", {})
    out = []
    with open(path, newline="") as fh:
        for rec in csv.DictReader(fh):
            row = {}
            for k, v in rec.items():
                kind = types.get(k, "str")
                if kind == "str":
                    row[k] = v
                elif v == "":
                    row[k] = None
                elif kind == "int":
                    row[k] = int(v)
                elif kind == "float":
                    row[k] = float(v)
                else:
                    row[k] = v == "true"
            out.append(row)
    return out
