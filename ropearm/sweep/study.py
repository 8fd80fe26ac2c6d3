"""Ready-made studies (sweep specs shipped with ropearm) and the plots of sweep results.

* ``fmax-vs-stiffness`` (paper Sec. 3.2): the highest natural frequency over a grid of scale
  factors on K_cv (connecting ropes) and K_dv (driving ropes); the paper scales each by 10
  (3.84 kHz and 1.27 kHz against 1.217 kHz) to show that K_cv dominates f_max.
* ``step-bound-vs-modulus`` (paper Sec. 4): the measured RK4 step bound (bisection on
  Numerical Example 1) against a factor on both ropes' Young's moduli, the pretension
  scaled with them (the same prestrain: 200 N on ropes 100 times softer buckles the
  straight arm, see docs/reproduction.md); the paper: E / 100 gives a 10 x larger bound.

Plots use matplotlib's Agg canvas directly (no pyplot, no global backend change) and write
PNG files.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from ..model.errors import ModelError
from . import table as tb

PLOT_FILE = "plot.png"

# the paper's figures (MODEL.md section 6)
PAPER_F_MAX_HZ = 1217.0
PAPER_F_KC10_HZ = 3840.0
PAPER_F_KD10_HZ = 1270.0
PAPER_RK4_PREDICTED_S = 3.8e-4
PAPER_RK4_OBSERVED_S = 4.0e-4


def _folder():
    return resources.files("ropearm.sweep").joinpath("studies")


def list_studies() -> dict[str, str]:
    """Name -> description of every shipped study."""
    out = {}
    for entry in sorted(_folder().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".json"):
            out[entry.name[:-5]] = json.loads(entry.read_text()).get("description", "")
    return out


def load_study(name: str, *, preset: str | None = None) -> dict:
    """The spec (a dict, not yet validated) of a shipped study; ``preset`` replaces the base
    job's model (for example ``small`` for a quick run)."""
    known = list_studies()
    if name not in known:
        raise ModelError("--study", f"unknown study {name!r}; known: {sorted(known)}")
    spec = json.loads(_folder().joinpath(f"{name}.json").read_text())
    if preset is not None:
        spec = with_preset(spec, preset)
    return spec


def with_preset(spec: dict, preset: str) -> dict:
    """``spec`` with the base job on preset ``preset`` (any ``model`` removed)."""
    job = {k: v for k, v in spec.get("job", {}).items() if k != "model"}
    job["preset"] = preset
    return {**spec, "job": job}


# ---------------------------------------------------------------------------------- plots
def _figure(ncols: int, width: float = 5.2, height: float = 4.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width * ncols, height))
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, k + 1) for k in range(ncols)]
    return fig, axes


def _ok(rows: Sequence[dict], *cols: str) -> list[dict]:
    return [
        r for r in rows if r["status"] == "succeeded" and all(r.get(c) is not None for c in cols)
    ]


def _meta(out_dir: Path) -> dict:
    return json.loads((out_dir / tb.SPEC).read_text())


def _log_axes(ax, xlabel: str, ylabel: str, title: str) -> None:
    """Log-log axes with labels, title, grid and legend."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)


def plot_sweep(out_dir: str | Path, path: str | Path | None = None) -> Path:
    """Plot the results in ``out_dir`` with the plot its spec names (``plot``; the generic
    one by default) into ``path`` (default ``out_dir/plot.png``); the PNG's path."""
    out = Path(out_dir)
    meta = _meta(out)
    rows = tb.read_table(out)
    spec = meta["spec"]
    kind = spec.get("plot", "generic")
    dest = Path(path) if path is not None else out / PLOT_FILE
    if kind == "fmax-vs-stiffness":
        return plot_fmax_vs_stiffness(rows, dest, paper=spec["job"]["model"]["name"] == "paper")
    if kind == "step-bound-vs-modulus":
        return plot_step_bound_vs_modulus(rows, dest, paper=spec["job"]["model"]["name"] == "paper")
    names = [p.get("name", p["path"]) for p in spec["parameters"]]
    return plot_generic(rows, dest, names, spec["figures"], title=spec["name"])


def plot_fmax_vs_stiffness(rows: Sequence[dict], path: str | Path, *, paper: bool = True) -> Path:
    """f_max against the K_cv and the K_dv scale factor (the other at 1), and over the grid."""
    rows = _ok(rows, "kc_scale", "kd_scale", "f_max_hz")
    fig, (ax, ax2) = _figure(2)
    for col, other, label, style in (
        ("kc_scale", "kd_scale", "K_cv scaled (K_dv x 1)", "o-"),
        ("kd_scale", "kc_scale", "K_dv scaled (K_cv x 1)", "s-"),
    ):
        line = sorted((r[col], r["f_max_hz"]) for r in rows if r[other] == 1.0)
        if line:
            ax.plot(*zip(*line, strict=True), style, label=label)
    if paper:
        ax.plot([1.0], [PAPER_F_MAX_HZ], "k*", ms=11, label="paper: 1217 Hz")
        ax.plot([10.0], [PAPER_F_KC10_HZ], "C0*", ms=13, mec="k", label="paper: K_cv x 10")
        ax.plot([10.0], [PAPER_F_KD10_HZ], "C1*", ms=13, mec="k", label="paper: K_dv x 10")
    _log_axes(
        ax,
        "scale factor on the stiffness matrix",
        "highest natural frequency f_max (Hz)",
        "f_max against K_cv and K_dv (paper Sec. 3.2)",
    )
    kcs = sorted({r["kc_scale"] for r in rows})
    kds = sorted({r["kd_scale"] for r in rows})
    grid = {(r["kc_scale"], r["kd_scale"]): r["f_max_hz"] for r in rows}
    if len(kcs) > 1 and len(kds) > 1:
        import numpy as np

        z = np.array([[grid.get((c, d), np.nan) for c in kcs] for d in kds])
        mesh = ax2.contourf(kcs, kds, z, levels=20, cmap="viridis")
        ax2.contour(kcs, kds, z, levels=10, colors="k", linewidths=0.4)
        fig.colorbar(mesh, ax=ax2, label="f_max (Hz)")
        ax2.set_xscale("log")
        ax2.set_yscale("log")
    ax2.set_xlabel("K_cv scale")
    ax2.set_ylabel("K_dv scale")
    ax2.set_title("f_max over both factors")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)


def plot_step_bound_vs_modulus(
    rows: Sequence[dict], path: str | Path, *, paper: bool = True
) -> Path:
    """Predicted and measured RK4 step bounds against the factor on Young's modulus."""
    fig, (ax, ax2) = _figure(2)
    pred = sorted((r["e_factor"], r["predicted_dt_max_s"]) for r in _ok(rows, "e_factor",
                  "predicted_dt_max_s"))  # fmt: skip
    meas = sorted((r["e_factor"], r["measured_dt_max_s"]) for r in _ok(rows, "e_factor",
                  "measured_dt_max_s"))  # fmt: skip
    if pred:
        ax.plot(*zip(*pred, strict=True), "o-", label="predicted beta / (2 pi f_max)")
    if meas:
        ax.plot(*zip(*meas, strict=True), "s--", label="measured (bisection, Example 1)")
    ref = next((v for f, v in pred if f == 1.0), None)
    if ref is not None:
        fs = [f for f, _ in pred]
        xs = [min(fs), max(fs)]
        ax.plot(xs, [ref * x**-0.5 for x in xs], "k:", lw=1, label="slope -1/2 (f ~ sqrt(E))")
    bad = [r for r in rows if r["status"] == "diverged" and r.get("e_factor") is not None]
    for r in bad:
        ax.axvline(r["e_factor"], color="r", alpha=0.3)
    if paper:
        ax.plot([1.0], [PAPER_RK4_PREDICTED_S], "k*", ms=11, label="paper: 3.8e-4 s predicted")
        ax.plot(
            [1.0, 0.01],
            [PAPER_RK4_OBSERVED_S, 10 * PAPER_RK4_OBSERVED_S],
            "r*",
            ms=11,
            label="paper: observed, E / 100 -> x 10",
        )
    _log_axes(
        ax,
        "factor on Young's modulus (and pretension)",
        "RK4 step bound (s)",
        "RK4 step bound against Young's modulus (paper Sec. 4)",
    )
    ratio = sorted(
        (r["e_factor"], r["measured_over_predicted"])
        for r in _ok(rows, "e_factor", "measured_over_predicted")
    )
    if ratio:
        ax2.plot(*zip(*ratio, strict=True), "s-")
    ax2.axhline(1.0, color="k", lw=0.8)
    ax2.set_xscale("log")
    ax2.set_xlabel("factor on Young's modulus (and pretension)")
    ax2.set_ylabel("measured / predicted bound")
    ax2.set_title("how far the prediction holds")
    ax2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)


def _numeric(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def plot_generic(
    rows: Sequence[dict],
    path: str | Path,
    parameters: Sequence[str],
    figures: Sequence[str],
    title: str = "",
) -> Path:
    """Each numeric figure (up to 6) against the first parameter; one line per value of
    the second (up to 8), the rest pooled."""
    x = parameters[0]
    ok = [r for r in rows if r["status"] in ("succeeded", "diverged") and _numeric(r.get(x))]
    figs = [f for f in figures if any(_numeric(r.get(f)) for r in ok)][:6]
    fig, axes = _figure(max(1, len(figs)), width=4.6)
    groups: dict[Any, list[dict]] = {}
    second = parameters[1] if len(parameters) > 1 else None
    for r in ok:
        groups.setdefault(r.get(second) if second else None, []).append(r)
    if len(groups) > 8:
        groups = {None: ok}
    xs = [r[x] for r in ok]
    logx = bool(xs) and min(xs) > 0 and max(xs) / min(xs) > 50
    for ax, f in zip(axes, figs, strict=False):
        for key, members in sorted(groups.items(), key=lambda kv: (kv[0] is None, kv[0])):
            pts = sorted((r[x], r[f]) for r in members if _numeric(r.get(f)))
            if pts:
                label = f"{second} = {key:g}" if second and key is not None else None
                ax.plot(*zip(*pts, strict=True), "o-", ms=3, label=label)
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(x)
        ax.set_ylabel(f)
        ax.grid(True, alpha=0.3)
        if second and len(groups) > 1:
            ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)
