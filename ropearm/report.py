"""The reproduction report: ``ropearm report`` rewrites ``docs/reproduction.md`` and figures.

It recomputes every figure of MODEL.md section 6 with the calibrated ``paper`` preset and
puts it beside the paper's number. Figures need matplotlib (``pip install -e '.[docs]'``).
"""

from __future__ import annotations

import math
import platform
from pathlib import Path

import numpy as np

from . import __version__
from .compiled import Model
from .enums import EXPLICIT_METHODS, FORMULATIONS
from .modal import modal_analysis
from .model.presets import preset
from .sim.simulate import simulate
from .sim.state import EXAMPLE1_STATE, example1_state, initial_state
from .sim.tableaux import tableau
from .stability import amplification, imaginary_axis_bound, measured_step_bound


def _softened(model: Model, factor: float) -> Model:
    d = model.description
    return model.with_description(
        d.replace_values(
            {
                "driving_ropes[*].youngs_modulus_pa": d.driving_ropes[0].youngs_modulus_pa * factor,
                "groups[*].connecting_rope.youngs_modulus_pa": d.groups[
                    0
                ].connecting_rope.youngs_modulus_pa
                * factor,
                "driving_ropes[*].pretension_n": d.driving_ropes[0].pretension_n * factor,
            }
        )
    )


def compute() -> dict:
    """Every number of the report (takes about half a minute)."""
    model = Model(preset("paper"))
    out: dict = {}
    el = modal_analysis(model)
    out["modal"] = el
    out["f_kc10"] = modal_analysis(model, kc_scale=10.0).f_max_hz
    out["f_kd10"] = modal_analysis(model, kd_scale=10.0).f_max_hz
    rc = modal_analysis(model, variant="rigid-connecting")
    out["f_rc"], out["f_rc_reduced"] = rc.f_max_hz, rc.reduced.f_max_hz
    out["exact"] = modal_analysis(model, exact=True)
    beta = imaginary_axis_bound(tableau("rk4"))
    out["beta"] = beta
    out["pred_el"] = beta / (2 * math.pi * el.f_max_hz)
    out["pred_rc"] = beta / (2 * math.pi * rc.f_max_hz)
    out["pred_rc_reduced"] = beta / (2 * math.pi * rc.reduced.f_max_hz)
    study = []
    for factor in (1.0, 0.1, 0.01):
        m = _softened(model, factor) if factor != 1.0 else model
        f = modal_analysis(m).f_max_hz
        pred = beta / (2 * math.pi * f)
        dt, _ = measured_step_bound(m, "rk4", guess=pred)
        study.append({"factor": factor, "f_max_hz": f, "predicted_s": pred, "measured_s": dt})
    out["study"] = study
    out["example1"] = simulate(model, example1_state(model), t_end=1.0, dt=3e-4, decimation=1)
    # CPU time as the CLI runs it (outputs every 10th step), median of three
    cpu = [
        simulate(model, example1_state(model), t_end=1.0, dt=3e-4, decimation=10).cpu_s
        for _ in range(3)
    ]
    out["example1_cpu_s"] = sorted(cpu)[1]
    out.update(_example2())
    rc = model.with_variant("rigid-connecting")
    out["rc100"] = simulate(
        rc, initial_state(rc, EXAMPLE1_STATE), t_end=100.0, dt=2.5e-3, decimation=400
    )
    return out


def _example_run(name: str, **fields) -> dict:
    """Example ``name`` on the paper preset through the job core, as ``ropearm simulate
    --example NAME --json`` runs it: its summary."""
    from . import jobs
    from .examples import example_fields, example_summary

    fields = example_fields(name, preset("paper"), {"preset": "paper", **fields})
    job = jobs.parse("simulation", fields)
    outcome = jobs.run(job)
    return example_summary(name, job, outcome.value, outcome.summary)


def _example2() -> dict:
    """Numerical Example 2 (MODEL.md section 6): the benchmark in both formulations (CPU:
    median of three runs of the reduced one) and the paper's literal open-loop case."""
    runs = [_example_run("2") for _ in range(3)]
    reduced = sorted(runs, key=lambda r: r["cpu_s"])[1]
    return {
        "example2_reduced": reduced,
        "example2_expansion": _example_run("2", formulation="expansion"),
        "example2_open_loop": _example_run("2-open-loop"),
    }


def _rel(a: float, b: float) -> str:
    pct = round((a / b - 1.0) * 100, 1)
    return f"{pct + 0.0:+.1f} %"  # + 0.0: no "-0.0"


def _figures(data: dict, folder: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    names = []
    # Fig. 8: stability regions of explicit RK1-4
    fig, ax = plt.subplots(figsize=(6, 5))
    xs, ys = np.meshgrid(np.linspace(-3.5, 1.0, 500), np.linspace(-3.5, 3.5, 600))
    z = xs + 1j * ys
    for i, name in enumerate(EXPLICIT_METHODS):
        color = f"C{i}"
        tab = tableau(name)
        ax.contour(xs, ys, amplification(tab, z), levels=[1.0], colors=color)
        beta = imaginary_axis_bound(tab)
        label = f"{name.upper()}: beta = {beta:.4f}" if beta > 0 else f"{name.upper()}: none"
        ax.plot([], [], color=color, label=label)
        if beta > 0:
            ax.plot([0, 0], [-beta, beta], "o", color=color, ms=6)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("Re(lambda h)")
    ax.set_ylabel("Im(lambda h)")
    ax.set_title("|E(lambda h)| = 1 of explicit Runge-Kutta methods")
    ax.legend(loc="lower left")
    ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(folder / "stability_regions.png", dpi=110)
    plt.close(fig)
    names.append("stability_regions.png")
    # Fig. 7: conservation errors of Example 1
    res = data["example1"]
    t = res.times
    p = res.output("linear_momentum")
    h = res.output("angular_momentum")
    e = res.total_energy
    fig, ax = plt.subplots(figsize=(7, 4))
    for series, label in ((p, "linear momentum"), (h, "angular momentum")):
        err = np.linalg.norm(series - series[0], axis=1) / np.linalg.norm(series[0])
        ax.semilogy(t[1:], np.maximum(err[1:], 1e-20), label=label)
    ax.semilogy(t[1:], np.maximum(np.abs(e[1:] - e[0]) / abs(e[0]), 1e-20), label="energy")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("relative error")
    ax.set_title("Numerical Example 1, RK4, dt = 3e-4 s")
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / "example1_conservation.png", dpi=110)
    plt.close(fig)
    names.append("example1_conservation.png")
    # step bound against Young's modulus
    st = data["study"]
    fig, ax = plt.subplots(figsize=(6, 4))
    fac = [s["factor"] for s in st]
    ax.loglog(fac, [s["predicted_s"] for s in st], "o-", label="predicted beta / (2 pi f_max)")
    ax.loglog(fac, [s["measured_s"] for s in st], "s--", label="measured (bisection)")
    ax.set_xlabel("Young's modulus factor (pretension scaled alike)")
    ax.set_ylabel("RK4 step bound (s)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / "step_bound_vs_modulus.png", dpi=110)
    plt.close(fig)
    names.append("step_bound_vs_modulus.png")
    return names


def _example2_rows(data: dict) -> list[str]:
    """The report rows of Numerical Example 2 (``ropearm simulate --example 2`` and
    ``--example 2-open-loop``)."""
    rows = []
    for form in FORMULATIONS:
        r = data[f"example2_{form}"]
        drift = max(r["max_rel_err_linear_momentum"], r["max_rel_err_angular_momentum"])
        rows.append(
            f"| Example 2 ({form}): rigid ropes, motor tensions from the LQR feedback, 100 s at "
            f"dt 0.1 s, CPU (s) | 59 | {r['cpu_s']:.3g} | {59.0 / r['cpu_s']:.0f} x faster | "
            f"final group bending {r['final_max_group_bending_rad']:.1e} rad, momentum drift "
            f"{drift:.1e}, tensions {r['min_tension_n']:.0f} to {r['max_tension_n']:.0f} N; "
            "see [control.md](control.md) |"
        )
    o = data["example2_open_loop"]
    rows.append(
        "| Example 2 as the paper states it (constant tension T0): growth rate (1/s) | "
        f"stable (as printed) | {o['growth_rate_measured_per_s']:.4g} measured, "
        f"{o['growth_rate_predicted_per_s']:.4g} predicted | "
        f"{o['growth_rate_rel_error'] * 100:+.2f} % | the straight arm buckles "
        f"({o['unstable_modes']} unstable modes of the linearization); MODEL.md section 6 |"
    )
    return rows


def render(data: dict, figures: list[str]) -> str:
    el = data["modal"]
    res = data["example1"]
    cons = res.conservation()
    st = data["study"]
    ratio = st[2]["measured_s"] / st[0]["measured_s"]
    rows = [
        ("highest natural frequency, elastic (Hz)", 1217.0, el.f_max_hz, "calibrated"),
        ("same with K_cv x 10 (Hz)", 3840.0, data["f_kc10"], "prediction"),
        ("same with K_dv x 10 (Hz)", 1270.0, data["f_kd10"], "prediction"),
        (
            "highest frequency of (M_v, K_dv), full coordinates (Hz)",
            223.0,
            data["f_rc"],
            "calibrated",
        ),
        ("RK4 step bound, elastic, predicted (s)", 3.8e-4, data["pred_el"], "prediction"),
        (
            "RK4 step bound, elastic, observed in simulation (s)",
            4.0e-4,
            st[0]["measured_s"],
            "bisection on Example 1",
        ),
        ("RK4 step bound, rigid-connecting (s)", 2e-3, data["pred_rc"], "from (M_v, K_dv)"),
        ("Young's modulus / 100: step bound factor", 10.0, ratio, "measured, pretension / 100"),
    ]
    lines = [
        "# Reproduction of the paper's figures",
        "",
        f"Generated by `ropearm report` (ropearm {__version__}, {platform.machine()}, "
        f"Python {platform.python_version()}) with the calibrated `paper` preset "
        "(see [calibration.md](calibration.md)). Regenerate with `ropearm report` "
        "(figures need `pip install -e '.[docs]'`).",
        "",
        "## Paper against ropearm",
        "",
        "| quantity | paper | ropearm | difference | note |",
        "|---|---|---|---|---|",
    ]
    for name, paper, ours, note in rows:
        lines.append(f"| {name} | {paper:.4g} | {ours:.4g} | {_rel(ours, paper)} | {note} |")
    cpu = data["example1_cpu_s"]
    lines += [
        f"| Example 1: CPU time for 1 s simulated (s) | about 1000 | {cpu:.3g} | "
        f"{1000.0 / cpu:.0f} x faster | RK4, dt = 3e-4 s, compiled loop |",
        f"| Example 1: max relative error of momentum | < 1e-18 (as printed) | "
        f"{max(cons['max_rel_err_linear_momentum'], cons['max_rel_err_angular_momentum']):.2e}"
        " | - | linear / angular, double precision |",
        f"| Example 1: max relative error of energy | < 1e-6 | {cons['max_rel_err_energy']:.2e}"
        " | - | |",
        *_example2_rows(data),
        f"| Example 2, stable analogue: rigid-connecting, 100 s, dt 2.5e-3 s, CPU (s) | - | "
        f"{data['rc100'].cpu_s:.3g} | - | momentum drift "
        f"{data['rc100'].conservation()['max_rel_err_angular_momentum']:.1e}, joints equal |",
        "",
        "Notes:",
        "",
        "- The two calibrated figures fix the two rope stiffnesses; the others are predictions.",
        f"- The exactly constrained rigid-connecting system (each group's joints equal, "
        f"reduced to 16 coordinates) has f_max = {data['f_rc_reduced']:.3g} Hz and an RK4 "
        f"bound of {data['pred_rc_reduced']:.3g} s; the paper's 223 Hz / 2e-3 s is "
        "`(M_v, K_dv)` in the full 66 coordinates, with K_cv simply dropped.",
        f"- The exact linearization of the implemented dynamics (automatic differentiation, "
        f"with the geometric stiffness of the 200 N pretension) gives f_max = "
        f"{data['exact'].f_max_hz:.5g} Hz, "
        f"{data['exact'].settings['exact_vs_paper_f_max_rel'] * 100:+.2f} % from the paper's "
        "K_v; the measured step bound follows it.",
        "- Young's modulus study: both rope kinds softened by the factor, and the pretension "
        "with them (the same prestrain). Keeping 200 N on ropes 100 times softer buckles the "
        "straight arm: the exact linearization has negative eigenvalues there, which the "
        "paper's K_v (without geometric stiffness) cannot show.",
        "- The paper prints 1e-18 for momentum, below double precision's 2.2e-16 per "
        "operation; ropearm's drift is at the level of the RK4 truncation error.",
        "",
        "## Natural frequencies (paper Table 1 layout)",
        "",
        "| # | lowest ten nonzero (Hz) | highest ten (Hz) |",
        "|---|---|---|",
    ]
    f = el.frequencies_hz
    low = f[el.n_zero_modes : el.n_zero_modes + 10]
    high = f[-10:]
    for i in range(10):
        lines.append(f"| {i + 1} | {low[i]:.4f} | {high[i]:.2f} |")
    lines += [
        "",
        f"Six zero frequencies (rigid-body modes of the free-floating system) precede them; "
        f"{f.size} coordinates in all.",
        "",
        "## Step bound against Young's modulus",
        "",
        "| factor on E (and T0) | f_max (Hz) | predicted bound (s) | measured bound (s) |",
        "|---|---|---|---|",
    ]
    for s in st:
        lines.append(
            f"| {s['factor']:g} | {s['f_max_hz']:.5g} | {s['predicted_s']:.4g} | "
            f"{s['measured_s']:.4g} |"
        )
    lines += [
        "",
        "Divergence criterion of the measured bound: a 1 s run of Numerical "
        "Example 1 is unstable when its state stops being finite or its total energy "
        "departs from the initial value by more than 1 %.",
        "",
    ]
    if figures:
        lines += ["## Figures", ""]
        titles = {
            "stability_regions.png": "Stability regions of explicit RK1-4 (paper Fig. 8)",
            "example1_conservation.png": "Conservation errors of Numerical Example 1 "
            "(paper Fig. 7)",
            "step_bound_vs_modulus.png": "RK4 step bound against Young's modulus",
        }
        for name in figures:
            lines += [f"### {titles[name]}", "", f"![{titles[name]}](figures/{name})", ""]
    return "\n".join(lines)


def write_report(path: Path = Path("docs/reproduction.md"), figures: bool = True) -> Path:
    data = compute()
    names = _figures(data, path.parent / "figures") if figures else []
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(data, names))
    return path
