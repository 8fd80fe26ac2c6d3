"""Linear feedback laws on the drive channels, as data (the ``"feedback"`` key of the inputs).

The run-time law: its parsing and checks and what the compiled loop evaluates, beside the
input signals that carry it (:mod:`.signals`) and its sensors (:mod:`.sensors`). Its design
(LQR) is :mod:`ropearm.control.lqr`, which the simulator never imports; ``ropearm.control``
re-exports these names.

``{"sensors": [...], "gain": K, "y_op": null, "period_s": null, "drive_min": null,
"drive_max": null}``: the drive command of every rope is

    u_drive = clamp(u_ff(t) - K (S x - y_op), drive_min, drive_max)

with ``S`` the sensor matrix of the named sensor blocks (:mod:`.sensors`, ``y = S x``),
``K`` n_ropes x n_y (drive unit per sensor unit: m/rad, m s/rad for ``l_drive``; N/rad,
N s/rad for ``motor_tension``), ``u_ff`` the drive signals of the same inputs (``l_drive``
or ``motor_tension``: the feedforward / operating point), ``y_op`` the sensor values at the
operating point (null: zeros) and the bounds numbers or per-rope lists (null: none).

``period_s`` null: continuous, evaluated by the compiled loop at every stage of every step
(implicit midpoint: at every Newton iterate's midpoint). A number: digital, the whole command
(feedforward included) computed from the state at t = k period_s (the start of the step at
that time) and held until the next sample (zero-order hold); ``period_s`` must be a whole
multiple (to 1e-9 relative) of the step.

The reel-in rate input (``l_drive_rate``, m/s: only capstan friction reads it) is, for the
continuous law, ``u_ff_rate - K S xdot`` where ``xdot`` is the state derivative of the
previous stage evaluated (the previous step's last stage at a step's first stage; zeros at
the very start of a run), and 0 for a rope whose command is clamped; for the digital law it
is 0 (the held command does not move). The rigid variant's drive has no rate.

The commanded drive of every output sample is returned by ``simulate`` as
``result.drive_command`` (n_samples x n_ropes, m or N); :meth:`FeedbackLaw.command`
recomputes it from a state (exactly, for the continuous law), and
:func:`ropearm.control.feedback.drive_command` from a result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..codegen.contract import FB_HEADER
from ..model import checks as ck
from ..model.errors import ModelError
from .sensors import SENSORS, block_size, sensor_matrix

KEYS = ("sensors", "gain", "y_op", "period_s", "drive_min", "drive_max")
PATH = "inputs.feedback"


def _finite(field: str, v: Any) -> float:
    return ck.number(field, v)


def _bound(field: str, v: Any, n_ropes: int) -> list[float] | float | None:
    if v is None:
        return None
    if isinstance(v, Sequence) and not isinstance(v, (str, bytes)):
        if len(v) != n_ropes:
            raise ModelError(field, f"must be a number or one number per rope ({n_ropes}), "
                             f"got {len(v)} items")  # fmt: skip
        return [_finite(f"{field}[{i}]", x) for i, x in enumerate(v)]
    return _finite(field, v)


def parse_feedback(d: Any, n_ropes: int, path: str = PATH) -> dict[str, Any] | None:
    """The model-free checks of a feedback law's JSON (keys, sensor names, gain rows, finite
    numbers, bounds): its normalised JSON dict (None for null). The checks that need the
    model and the step (gain columns, y_op length, period) are :meth:`FeedbackLaw.build`'s."""
    if d is None:
        return None
    if isinstance(d, FeedbackLaw):
        d = d.to_dict()
    d = ck.mapping(path, d, ["sensors", "gain"], KEYS[2:])
    names = ck.sequence(f"{path}.sensors", d["sensors"], min_len=1)
    for i, n in enumerate(names):
        if not isinstance(n, str) or n not in SENSORS:
            raise ModelError(
                f"{path}.sensors[{i}]", f"unknown sensor {n!r}; known sensors are {sorted(SENSORS)}"
            )
    rows = ck.sequence(f"{path}.gain", d["gain"])
    if len(rows) != n_ropes:
        raise ModelError(f"{path}.gain", f"must have one row per rope ({n_ropes}), got {len(rows)}")
    gain = []
    for r, row in enumerate(rows):
        row = ck.sequence(f"{path}.gain[{r}]", row)
        if r and len(row) != len(gain[0]):
            raise ModelError(f"{path}.gain[{r}]", f"must have {len(gain[0])} columns like row 0, "
                             f"got {len(row)}")  # fmt: skip
        gain.append([_finite(f"{path}.gain[{r}][{c}]", v) for c, v in enumerate(row)])
    y_op = d.get("y_op")
    if y_op is not None:
        seq = ck.sequence(f"{path}.y_op", y_op)
        y_op = [_finite(f"{path}.y_op[{i}]", v) for i, v in enumerate(seq)]
    period = d.get("period_s")
    if period is not None:
        period = ck.number(f"{path}.period_s", period, lo=0.0, lo_open=True, hi=1e7)
    lo = _bound(f"{path}.drive_min", d.get("drive_min"), n_ropes)
    hi = _bound(f"{path}.drive_max", d.get("drive_max"), n_ropes)
    if lo is not None and hi is not None:
        lo_v, hi_v = np.broadcast_to(lo, n_ropes), np.broadcast_to(hi, n_ropes)
        bad = np.flatnonzero(lo_v > hi_v)
        if bad.size:
            raise ModelError(f"{path}.drive_min", f"must be <= drive_max (rope {int(bad[0])}: "
                             f"{lo_v[bad[0]]} > {hi_v[bad[0]]})")  # fmt: skip
    return {
        "sensors": list(names),
        "gain": gain,
        "y_op": y_op,
        "period_s": period,
        "drive_min": lo,
        "drive_max": hi,
    }


def check_law_shape(spec: dict[str, Any], top, dt: float | None = None, path: str = PATH) -> int:
    """The checks of a parsed law (:func:`parse_feedback`) that need the topology: gain
    columns and ``y_op`` against the sensors' size n_y, and (when the step ``dt`` in s is
    known) ``period_s`` a whole multiple of it. Returns n_y; raises :class:`ModelError`
    naming the field. Needs no generated code (the job core runs it before building)."""
    ny = sum(block_size(top, name) for name in spec["sensors"])
    cols = len(spec["gain"][0]) if spec["gain"] else 0
    if cols != ny:
        raise ModelError(
            f"{path}.gain",
            f"must be n_ropes x n_y = {top.n_ropes} x {ny} (sensors {spec['sensors']}: "
            f"{ny} values), got {len(spec['gain'])} x {cols}",
        )
    if spec["y_op"] is not None and len(spec["y_op"]) != ny:
        raise ModelError(f"{path}.y_op", f"must have n_y = {ny} values, got {len(spec['y_op'])}")
    period = spec["period_s"]
    if period is not None and dt is not None:
        ratio = period / dt
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ModelError(
                f"{path}.period_s",
                f"must be a whole multiple (>= 1) of the step dt = {dt:g} s, got {period:g} s",
            )
    return ny


@dataclass(frozen=True, eq=False)
class FeedbackLaw:
    """A validated law for one model: ``S`` (n_y x nx), ``K`` (n_ropes x n_y), ``y_op``
    (n_y), bounds ``lo``/``hi`` (n_ropes; -inf/+inf where none), ``period_s`` (s; None:
    continuous); ``spec`` its normalised JSON."""

    spec: dict[str, Any]
    S: np.ndarray
    labels: tuple[str, ...]
    K: np.ndarray
    y_op: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    period_s: float | None

    @classmethod
    def build(cls, model, d: Any, dt: float | None = None, path: str = PATH) -> FeedbackLaw:
        """Validate ``d`` (the ``feedback`` JSON) for ``model`` and the step ``dt`` (s; the
        period check is skipped when None); raises :class:`ModelError` naming the field."""
        n_ropes = model.topology.n_ropes
        spec = parse_feedback(d, n_ropes, path)
        if spec is None:
            raise ModelError(path, "must be a feedback law object")
        ny = check_law_shape(spec, model.topology, dt, path)
        S, labels = sensor_matrix(model, spec["sensors"], f"{path}.sensors")
        assert S.shape[0] == ny
        K = np.array(spec["gain"], dtype=float).reshape(n_ropes, ny)
        y_op = np.zeros(ny) if spec["y_op"] is None else np.array(spec["y_op"], dtype=float)
        period = spec["period_s"]
        lo = np.broadcast_to(-np.inf if spec["drive_min"] is None else spec["drive_min"], n_ropes)
        hi = np.broadcast_to(np.inf if spec["drive_max"] is None else spec["drive_max"], n_ropes)
        return cls(spec, S, tuple(labels), K, y_op, lo.astype(float), hi.astype(float), period)

    @property
    def n_y(self) -> int:
        return self.S.shape[0]

    def to_dict(self) -> dict[str, Any]:
        return dict(self.spec)

    def encode(self) -> np.ndarray:
        """The compiled loop's feedback block (layout: ``ropearm_loop.h``)."""
        head = [float(self.n_y), float(self.period_s or 0.0)]
        assert len(head) == FB_HEADER
        return np.concatenate(
            [head, self.S.ravel(), self.K.ravel(), self.y_op, self.lo, self.hi]
        ).astype(float)

    def initial_state(self, model) -> np.ndarray:
        """The loop's feedback state at the start of a run (zeros: 1 + n_ropes + nx)."""
        return np.zeros(1 + model.topology.n_ropes + model.nx)

    def command(self, x: np.ndarray, u_ff: np.ndarray) -> np.ndarray:
        """``clamp(u_ff - K (S x - y_op), lo, hi)`` for one state ``x`` (nx) and the
        feedforward drive ``u_ff`` (n_ropes; m or N), or row by row for 2-D arrays."""
        x = np.asarray(x, dtype=float)
        y = x @ self.S.T - self.y_op
        return np.clip(np.asarray(u_ff, dtype=float) - y @ self.K.T, self.lo, self.hi)


__all__ = ["FeedbackLaw", "check_law_shape", "parse_feedback"]
