"""Simulation results: arrays, conservation figures, ``.npz`` (with JSON metadata) and CSV."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics.layout import Layout
from ..dynamics.topology import Topology
from ..fileio import atomic_write
from ..model.description import ModelDescription


def json_safe(obj: Any) -> Any:
    """``obj`` with every NaN or inf float replaced by None (valid JSON)."""
    if isinstance(obj, float | np.floating):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    return obj


def _rel_drift(series: np.ndarray) -> float:
    """max_t |s(t) - s(0)| / |s(0)| (absolute when |s(0)| is zero)."""
    if series.shape[0] == 0:
        return 0.0
    s = series.reshape(series.shape[0], -1)
    ref = float(np.linalg.norm(s[0]))
    dev = float(np.max(np.linalg.norm(s - s[0], axis=1)))
    return dev / ref if ref > 0 else dev


@dataclass
class SimulationResult:
    """Time series of a run: ``times`` (s), ``states`` (n x nx), ``outputs`` (n x ny).

    ``metadata`` holds the model description, the settings and the ropearm version, and
    travels with the result into every file it is saved to.
    """

    times: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    metadata: dict[str, Any]
    cpu_s: float = 0.0  # CPU time (s) of the thread that ran the integration
    wall_s: float = 0.0
    steps: int = 0
    diverged: bool = False
    message: str = ""
    #: the commanded drive of every sample (n_samples x n_ropes; reel-in m, or motor
    #: tension N for ``rigid``): the drive signals, or with a feedback law its command
    drive_command: np.ndarray | None = None
    _layouts: tuple[Layout, Layout] | None = field(default=None, repr=False)

    # ------------------------------------------------------------------ access
    def layouts(self) -> tuple[Layout, Layout]:
        """The (state, output) layouts of this result's model."""
        return self._lay()

    def _lay(self) -> tuple[Layout, Layout]:
        if self._layouts is None:
            from ..dynamics.layout import output_layout, state_layout

            top = Topology(
                **{
                    k: (
                        tuple(v)
                        if k == "group_sizes"
                        else tuple(tuple(b) for b in v)
                        if k == "rope_bodies"
                        else v
                    )
                    for k, v in self.metadata["topology"].items()
                }
            )
            self._layouts = (state_layout(top), output_layout(top))
        return self._layouts

    def output(self, name: str) -> np.ndarray:
        """An output series by name, shape (n, *block shape); see ``output_layout``."""
        lay = self._lay()[1]
        if name not in lay.offsets():
            raise KeyError(f"output: unknown name {name!r}; known: {[n for n, _ in lay.blocks]}")
        k, shape = lay.offsets()[name]
        block = self.outputs[:, k : k + int(np.prod(shape))]
        return block[:, 0] if shape == (1,) else block.reshape(self.outputs.shape[0], *shape)

    def state(self, name: str) -> np.ndarray:
        """A state block series by name (``position``, ``quaternion``, ``joint_angles``, ...)."""
        lay = self._lay()[0]
        if name not in lay.offsets():
            raise KeyError(f"state: unknown name {name!r}; known: {[n for n, _ in lay.blocks]}")
        return self.states[:, lay.slice(name)]

    @property
    def has_contact(self) -> bool:
        """Whether the model has obstacles (and so the contact outputs)."""
        return "clearance" in self._lay()[1].offsets()

    @property
    def total_energy(self) -> np.ndarray:
        """Kinetic plus elastic energy (J): the ropes' and, with obstacles, the contact's."""
        energy = (
            self.output("kinetic_energy")
            + self.output("spring_energy")
            + self.output("rope_energy")
        )
        return energy + self.output("contact_energy") if self.has_contact else energy

    def _cumulative(self, rate: np.ndarray) -> np.ndarray:
        """The trapezoidal integral of ``rate`` (n x 3) over the samples from t = 0."""
        steps = np.diff(self.times)[:, None] * 0.5 * (rate[1:] + rate[:-1])
        return np.vstack([np.zeros((1, rate.shape[1])), np.cumsum(steps, axis=0)])

    def contact_impulse(self) -> np.ndarray:
        """The impulse (N*s, world) of the world-fixed obstacles on the arm from t = 0 to every
        sample (n x 3): the trapezoidal integral of ``world_contact_force`` over the samples
        (accurate to O(h^2) between the samples; keep every step for the closest balance)."""
        return self._cumulative(self.output("world_contact_force"))

    def contact_angular_impulse(self) -> np.ndarray:
        """The angular impulse (N*m*s, world) of the world-fixed obstacles about the moving
        centre of mass, as :meth:`contact_impulse`: the integral of ``world_contact_moment -
        com x world_contact_force`` (the rate of the angular momentum about the centre of mass
        that they cause)."""
        force, com = self.output("world_contact_force"), self.output("com")
        return self._cumulative(self.output("world_contact_moment") - np.cross(com, force))

    def conservation(self) -> dict[str, float]:
        """Maximal relative drifts from t = 0 of momentum and total mechanical energy; with
        obstacles, of each momentum less the world-fixed obstacles' (angular) impulse, since
        those exchange momentum with the world."""
        linear, angular = self.output("linear_momentum"), self.output("angular_momentum")
        if self.has_contact:
            linear = linear - self.contact_impulse()
            angular = angular - self.contact_angular_impulse()
        return {
            "max_rel_err_linear_momentum": _rel_drift(linear),
            "max_rel_err_angular_momentum": _rel_drift(angular),
            "max_rel_err_energy": _rel_drift(self.total_energy[:, None]),
        }

    def contact_figures(self) -> dict[str, Any]:
        """With obstacles: the least clearance (m), the largest contact force (N) and the
        world-fixed obstacles' impulse on the arm (N*s, world) over the run."""
        if not self.has_contact:
            return {}
        return {
            "min_clearance_m": float(np.min(self.output("min_clearance"))),
            "max_contact_force_n": float(np.max(self.output("max_contact_force"))),
            "contact_impulse_ns": [float(v) for v in self.contact_impulse()[-1]],
        }

    def summary(self) -> dict[str, Any]:
        """The figures the CLI prints with ``--json``."""
        tension = self.output("tension")
        settings = self.metadata.get("settings", {})
        out = {
            "model": self.metadata.get("model", {}).get("name"),
            "cpu_s": self.cpu_s,
            "wall_s": self.wall_s,
            "sim_time_s": float(self.times[-1] - self.times[0]) if self.times.size else 0.0,
            "steps": self.steps,
            "dt": settings.get("dt_s"),
            "method": settings.get("method"),
            "samples": int(self.times.size),
            **self.conservation(),
            # a model without driving ropes has no tension (null)
            "min_tension_n": float(tension.min()) if tension.size else None,
            "max_tension_n": float(tension.max()) if tension.size else None,
            "slack": bool(tension.size and tension.min() <= 0.0),
            "diverged": self.diverged,
            "message": self.message,
            **self.contact_figures(),
        }
        out["real_time_factor"] = out["sim_time_s"] / self.cpu_s if self.cpu_s > 0 else None
        return out

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write ``.npz`` atomically (temporary file, then rename); metadata as JSON inside."""
        path = Path(path)
        meta = dict(
            self.metadata,
            cpu_s=self.cpu_s,
            wall_s=self.wall_s,
            steps=self.steps,
            diverged=self.diverged,
            message=self.message,
        )

        extra = {} if self.drive_command is None else {"drive_command": self.drive_command}

        def write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(
                    fh,
                    times=self.times,
                    states=self.states,
                    outputs=self.outputs,
                    metadata=np.array(json.dumps(meta)),
                    **extra,
                )

        return atomic_write(path, write)

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        with np.load(Path(path), allow_pickle=False) as z:
            meta = json.loads(str(z["metadata"]))
            return cls(
                times=z["times"],
                states=z["states"],
                outputs=z["outputs"],
                metadata=meta,
                cpu_s=meta.pop("cpu_s", 0.0),
                wall_s=meta.pop("wall_s", 0.0),
                steps=meta.pop("steps", 0),
                diverged=meta.pop("diverged", False),
                message=meta.pop("message", ""),
                drive_command=z["drive_command"] if "drive_command" in z.files else None,
            )

    def model_description(self) -> ModelDescription:
        return ModelDescription.from_dict(self.metadata["model"])

    def column_names(self) -> list[str]:
        xl, yl = self._lay()
        return ["time_s"] + [f"x.{n}" for n in xl.names()] + [f"y.{n}" for n in yl.names()]

    def to_csv(self, path: str | Path, columns: list[str] | None = None) -> Path:
        """CSV with a header row; ``columns`` selects by prefix (for example ``tension``).

        The metadata goes beside it, to ``<path>.meta.json``."""
        names = self.column_names()
        data = np.column_stack([self.times, self.states, self.outputs])
        if columns:
            keep = [
                i
                for i, n in enumerate(names)
                if i == 0
                or any(
                    n.startswith(c) or n.startswith("x." + c) or n.startswith("y." + c)
                    for c in columns
                )
            ]
            names = [names[i] for i in keep]
            data = data[:, keep]
        path = Path(path)
        Path(str(path) + ".meta.json").write_text(json.dumps(self.metadata, indent=1))
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            w.writerows(data.tolist())
        return path
