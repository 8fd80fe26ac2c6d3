"""Input signals as data (never evaluated code): constant, ramp, sine, piecewise-linear table.

A :class:`InputSchedule` gives a signal to every input channel: the motor reel-in length of
every rope (m; its time derivative is the reel-in rate the friction model uses), and the
platform and tip wrenches (world frame, N and N*m). The C loop evaluates the signals; this
module validates them and encodes them as the flat table the loop reads (the kind codes come
from ``ropearm_loop.h``, through ``ropearm.codegen.contract``). An optional ``"feedback"``
law on the drive channels (the drive signals then being its feedforward) is described and
checked by :mod:`ropearm.sim.feedback`; it is encoded separately (a feedback block).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..codegen.contract import SIGNAL_KINDS
from ..model import checks as ck
from ..model.errors import ModelError
from .feedback import parse_feedback


@dataclass(frozen=True, slots=True)
class Constant:
    value: float = 0.0

    def encode(self) -> list[float]:
        return [float(SIGNAL_KINDS["constant"]), 1.0, self.value]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "constant", "value": self.value}


@dataclass(frozen=True, slots=True)
class Ramp:
    """Linear from ``start`` at ``t_start_s`` to ``end`` at ``t_end_s``, held outside."""

    t_start_s: float
    t_end_s: float
    start: float
    end: float

    def encode(self) -> list[float]:
        return [
            float(SIGNAL_KINDS["ramp"]),
            4.0,
            self.t_start_s,
            self.t_end_s,
            self.start,
            self.end,
        ]

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "ramp",
            "t_start_s": self.t_start_s,
            "t_end_s": self.t_end_s,
            "start": self.start,
            "end": self.end,
        }


@dataclass(frozen=True, slots=True)
class Sine:
    """``offset + amplitude * sin(2 pi frequency_hz t + phase_rad)``."""

    amplitude: float
    frequency_hz: float
    phase_rad: float = 0.0
    offset: float = 0.0

    def encode(self) -> list[float]:
        return [
            float(SIGNAL_KINDS["sine"]),
            4.0,
            self.offset,
            self.amplitude,
            self.frequency_hz,
            self.phase_rad,
        ]

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "sine",
            "amplitude": self.amplitude,
            "frequency_hz": self.frequency_hz,
            "phase_rad": self.phase_rad,
            "offset": self.offset,
        }


@dataclass(frozen=True, slots=True)
class Table:
    """Piecewise linear through (times_s[i], values[i]), held constant outside."""

    times_s: tuple[float, ...]
    values: tuple[float, ...]

    def encode(self) -> list[float]:
        m = len(self.times_s)
        return [
            float(SIGNAL_KINDS["table"]),
            float(1 + 2 * m),
            float(m),
            *self.times_s,
            *self.values,
        ]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "table", "times_s": list(self.times_s), "values": list(self.values)}


Signal = Constant | Ramp | Sine | Table


def parse_signal(d: Any, path: str) -> Signal:
    """A signal from JSON (a bare number is a constant)."""
    if isinstance(d, (Constant, Ramp, Sine, Table)):
        d = d.to_dict()
    if isinstance(d, (int, float)) and not isinstance(d, bool):
        return Constant(ck.number(path, d))
    if not isinstance(d, Mapping) or "kind" not in d:
        raise ModelError(
            path,
            "must be a number or an object with 'kind' in ['constant', 'ramp', 'sine', 'table']",
        )
    kind = ck.choice(f"{path}.kind", d["kind"], ["constant", "ramp", "sine", "table"])
    if kind == "constant":
        d = ck.mapping(path, d, ["kind", "value"])
        return Constant(ck.number(f"{path}.value", d["value"]))
    if kind == "ramp":
        d = ck.mapping(path, d, ["kind", "t_start_s", "t_end_s", "start", "end"])
        t0 = ck.number(f"{path}.t_start_s", d["t_start_s"], lo=0.0)
        t1 = ck.number(f"{path}.t_end_s", d["t_end_s"], lo=t0, lo_open=True)
        return Ramp(
            t0, t1, ck.number(f"{path}.start", d["start"]), ck.number(f"{path}.end", d["end"])
        )
    if kind == "sine":
        d = ck.mapping(path, d, ["kind", "amplitude", "frequency_hz"], ["phase_rad", "offset"])
        return Sine(
            ck.number(f"{path}.amplitude", d["amplitude"]),
            ck.number(f"{path}.frequency_hz", d["frequency_hz"], lo=0.0, hi=1e6),
            ck.number(f"{path}.phase_rad", d.get("phase_rad", 0.0)),
            ck.number(f"{path}.offset", d.get("offset", 0.0)),
        )
    d = ck.mapping(path, d, ["kind", "times_s", "values"])
    ts = ck.sequence(f"{path}.times_s", d["times_s"], min_len=1)
    vs = ck.sequence(f"{path}.values", d["values"], min_len=1)
    if len(ts) != len(vs):
        raise ModelError(
            f"{path}.values", f"must have as many items as times_s ({len(ts)}), got {len(vs)}"
        )
    times = tuple(ck.number(f"{path}.times_s[{i}]", t, lo=0.0) for i, t in enumerate(ts))
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            raise ModelError(f"{path}.times_s[{i}]", "must be strictly increasing")
    return Table(times, tuple(ck.number(f"{path}.values[{i}]", v) for i, v in enumerate(vs)))


WRENCH_FIELDS = ("platform_force", "platform_torque", "tip_force", "tip_torque")


DRIVE_KEYS = ("l_drive", "motor_tension")


@dataclass(frozen=True)
class InputSchedule:
    """Signals of every input channel; unset channels are zero.

    ``drive``: one signal per rope; ``drive_key`` says what it is: ``l_drive`` (motor reel-in
    length, m, positive pulls the rope in; elastic ropes) or ``motor_tension`` (N; the rigid
    variant). Wrenches: three signals each (world frame x, y, z; N or N*m). ``feedback``:
    the normalised JSON of a linear feedback law on the drive (:mod:`ropearm.sim.feedback`;
    None: open loop), its model-dependent checks done by ``simulate``.
    """

    drive: tuple[Signal, ...] = ()
    platform_force: tuple[Signal, Signal, Signal] = (Constant(), Constant(), Constant())
    platform_torque: tuple[Signal, Signal, Signal] = (Constant(), Constant(), Constant())
    tip_force: tuple[Signal, Signal, Signal] = (Constant(), Constant(), Constant())
    tip_torque: tuple[Signal, Signal, Signal] = (Constant(), Constant(), Constant())
    drive_key: str = "l_drive"
    feedback: dict[str, Any] | None = None

    @classmethod
    def parse(
        cls, d: Any, n_ropes: int, path: str = "inputs", drive_key: str = "l_drive"
    ) -> InputSchedule:
        """From JSON: ``{"l_drive": [signal per rope] | signal, "tip_force": [sx, sy, sz],
        ..., "feedback": {...}}`` (``motor_tension`` instead of ``l_drive`` for the rigid
        variant)."""
        if drive_key not in DRIVE_KEYS:
            raise ValueError(f"drive_key: must be one of {list(DRIVE_KEYS)}, got {drive_key!r}")
        if d is None:
            d = {}
        if isinstance(d, InputSchedule):
            if d.drive and d.drive_key != drive_key:
                raise ModelError(f"{path}.{d.drive_key}", f"this model takes {drive_key!r}")
            d = (
                d.to_dict()
                if d.drive
                else {k: v for k, v in d.to_dict().items() if k not in DRIVE_KEYS}
            )
            d = {drive_key if k in DRIVE_KEYS else k: v for k, v in d.items()}
        d = ck.mapping(path, d, [], [drive_key, *WRENCH_FIELDS, "feedback"])
        ld = d.get(drive_key, 0.0)
        if isinstance(ld, Sequence) and not isinstance(ld, (str, bytes)):
            if len(ld) != n_ropes:
                raise ModelError(
                    f"{path}.{drive_key}",
                    f"must have one signal per rope ({n_ropes}), got {len(ld)}",
                )
            drive = tuple(parse_signal(s, f"{path}.{drive_key}[{i}]") for i, s in enumerate(ld))
        else:
            drive = (parse_signal(ld, f"{path}.{drive_key}"),) * n_ropes
        wr = {}
        for name in WRENCH_FIELDS:
            val = d.get(name, [0.0, 0.0, 0.0])
            seq = ck.sequence(f"{path}.{name}", val)
            if len(seq) != 3:
                raise ModelError(f"{path}.{name}", f"must have 3 signals (x, y, z), got {len(seq)}")
            wr[name] = tuple(parse_signal(s, f"{path}.{name}[{i}]") for i, s in enumerate(seq))
        feedback = parse_feedback(d.get("feedback"), n_ropes, f"{path}.feedback")
        return cls(drive=drive, drive_key=drive_key, feedback=feedback, **wr)

    def encode(self) -> np.ndarray:
        parts: list[float] = []
        for s in self.drive:
            parts += s.encode()
        for name in WRENCH_FIELDS:
            for s in getattr(self, name):
                parts += s.encode()
        out = np.array(parts, dtype=float)
        if not np.all(np.isfinite(out)):
            raise ModelError("inputs", "signal values must be finite")
        return out

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            self.drive_key: [s.to_dict() for s in self.drive],
            **{n: [s.to_dict() for s in getattr(self, n)] for n in WRENCH_FIELDS},
        }
        if self.feedback is not None:
            out["feedback"] = self.feedback
        return out
