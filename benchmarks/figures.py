"""Regenerate the README's Performance table from the benchmarks' own figures.

Run: ``python benchmarks/figures.py [--quick] [--only NAME ...] [--out DIR] [--from DIR]
[--dry-run]``.

Runs every benchmark of :data:`BENCHMARKS` in its own process, one after the other (they time
things: never two at once), echoes its output, and collects its figures: from the JSON file
it writes with ``--json PATH`` (``bench_core``, ``bench_variants``, ``bench_fmu``,
``bench_web``), else from the lines it prints (``bench_modal``, ``bench_sweep``). Then it
rewrites the table between the markers ``<!-- performance:begin -->`` and
``<!-- performance:end -->`` of README.md, with the machine and the date in the caption and
the benchmark and date of every row beside it.

A row whose benchmark was not run (``--quick`` skips the ones marked ``slow``, over about 3
minutes: none at present, the longest, bench_variants, takes about 80 s on the 2-core
machine; ``--only`` runs only the named ones; ``bench_service`` is never run here: its row is
a range over repeated runs, kept with docs/service.md), failed, or did not print the figure,
keeps its previous text and date, and the caption says which rows were kept. ``--dry-run``
prints the table instead of writing README.md; ``--out DIR`` keeps the JSON files and logs;
``--from DIR`` reads the JSON files of such a folder instead of running the benchmarks (the
rows of a run already made, with its machine and date).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from machine import machine_info  # noqa: E402

README = HERE.parent / "README.md"
BEGIN, END = "<!-- performance:begin -->", "<!-- performance:end -->"
TIMEOUT_S = 3600


@dataclasses.dataclass(frozen=True)
class Benchmark:
    script: str
    writes_json: bool  # ``--json PATH``; otherwise its printed lines are parsed
    slow: bool = False  # more than ~3 minutes: skipped by --quick
    run_here: bool = True  # False: never run by this script (its rows are kept)
    parse: Callable[[str], dict] | None = None


def _number(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    if not m:
        raise KeyError(f"no line matching {pattern!r}")
    return float(m.group(1))


def parse_modal(text: str) -> dict:
    runs = re.search(r"measured RK4 bound \((\d+) runs\)\s+([0-9.]+) s", text)
    if not runs:
        raise KeyError("no 'measured RK4 bound' line")
    return {
        "modal_analysis_s": _number(r"modal_analysis\(paper\), warm cache\s+([0-9.]+) s", text),
        "measured_bound_runs": int(runs.group(1)),
        "measured_bound_s": float(runs.group(2)),
    }


def parse_sweep(text: str) -> dict:
    out = {"tasks": int(_number(r"\s(\d+) modal tasks of the paper preset", text))}
    for w in (1, 2):
        out[f"warm_{w}_tasks_per_s"] = _number(
            rf"{w} worker\(s\): cold .*? warm\s+([0-9.]+) tasks/s best", text
        )
    out["speedup"] = _number(r"speed-up 2 workers / 1 worker, warm: best ([0-9.]+)", text)
    return out


BENCHMARKS = {
    "bench_core": Benchmark("bench_core.py", True),
    "bench_modal": Benchmark("bench_modal.py", False, parse=parse_modal),
    "bench_variants": Benchmark("bench_variants.py", True),
    "bench_fmu": Benchmark("bench_fmu.py", True),
    "bench_service": Benchmark("bench_service.py", False, run_here=False),
    "bench_web": Benchmark("bench_web.py", True),
    "bench_control": Benchmark("bench_control.py", True),
    "bench_plan": Benchmark("bench_plan.py", True),
    "bench_scale": Benchmark("bench_scale.py", True),
    "bench_sweep": Benchmark("bench_sweep.py", False, slow=True, parse=parse_sweep),
}


@dataclasses.dataclass(frozen=True)
class Row:
    label: str
    bench: str
    value: Callable[[dict], str] | None  # from the benchmark's figures (None: always kept)
    target: str = ""


def _g(v: float, digits: int = 2) -> str:
    """``v`` to ``digits`` significant digits (all digits before the point), in exponent
    notation only below 1e-3."""
    if v == 0:
        return "0"
    if abs(v) < 1e-3:
        return f"{v:.1e}"
    decimals = max(digits - 1 - math.floor(math.log10(abs(v))), 0)
    return f"{round(v, decimals):.{decimals}f}"


def _drift(f: dict, key: str, unit: str) -> str:
    rel = f[f"{key}_momentum_drift_rel"]
    if rel is not None:
        return f"{key} {rel:.0e}"
    return f"{key} {f[f'{key}_momentum_drift_abs']:.0e} {unit}"


def _implicit(f: dict) -> str:
    if f["implicit_factor"] is None:
        return "no listed step keeps the tip within 1e-4 m"
    return (
        f"{_g(f['implicit_cpu_s'])} s at {f['implicit_factor']} x the RK4 bound "
        f"({_g(f['implicit_speedup'])} x faster than RK4 at its bound, {_g(f['rk4_cpu_s'])} s)"
    )


def _example2(f: dict) -> str:
    cpu = f"{_g(f['example2_cpu_s'] * 1e3)} ms CPU"
    if f["example2_diverged"]:
        return f"buckles at t = {_g(f['example2_stop_s'])} s ({cpu})"
    return f"runs to t = {_g(f['example2_stop_s'])} s ({cpu})"


def _viewer(f: dict) -> str:
    if f["update_browser_median_ms"] is None:
        return (
            f"not measured ({f.get('browser_not_measured_because') or 'no browser'}); "
            f"{_g(f['update_no_browser_median_ms'])} ms without a browser"
        )
    return f"{_g(f['update_browser_median_ms'])} ms median, p95 {_g(f['update_browser_p95_ms'])} ms"


def _plan_row(p: dict) -> str:
    ratio = p["naive"]["residual_vibration_j"] / p["plan"]["residual_vibration_j"]
    turn = [p[k]["platform_attitude_change_rad"] * 1e3 for k in ("plan", "naive")]
    return (
        f"{_g(p['solve_s'])} s ({p['iterations']} iterations); {ratio:.2g} x less; "
        f"{_g(turn[0], 3)} vs {_g(turn[1], 3)} mrad"
    )


ROWS = [
    Row(
        "RHS of the paper preset (60 joints, 50 springs, 15 ropes): in a C loop / per Python call",
        "bench_core",
        lambda f: f"{_g(f['rhs_us_in_c'], 3)} us / {_g(f['rhs_us_per_python_call'], 3)} us",
    ),
    Row(
        "Pinocchio `aba`, the same chain without ropes: in a C++ loop / per Python call",
        "bench_core",
        lambda f: (
            f"{_g(f['pinocchio_aba_us_in_compiled_loop'], 3)} us / "
            f"{_g(f['pinocchio_aba_us_per_python_call'], 3)} us"
        ),
    ),
    Row(
        "RHS / Pinocchio `aba`, like with like: compiled loops / Python calls",
        "bench_core",
        lambda f: (
            f"{f['rhs_over_pinocchio_aba_compiled_loop']:.2f} / "
            f"{f['rhs_over_pinocchio_aba_python_call']:.2f}"
        ),
        "<= 2 (compiled loops)",
    ),
    Row(
        "same RHS, capstan-friction variant, in a C loop",
        "bench_core",
        lambda f: f"{_g(f['rhs_us_in_c_capstan_variant'])} us",
    ),
    Row("one RK4 step", "bench_core", lambda f: f"{_g(f['rk4_step_us'])} us"),
    Row(
        "Numerical Example 1 (1 s, dt = 3e-4 s, RK4), CPU",
        "bench_core",
        lambda f: (
            f"{_g(f['example1_cpu_s'])} s (real-time factor {_g(f['example1_real_time_factor'])})"
        ),
        "<= 0.5 s (paper: ~1000 s)",
    ),
    Row(
        "cold build of the paper preset (graph, C generation, compile): median (range) of 3",
        "bench_core",
        lambda f: (
            f"{_g(f['cold_build_s'])} s ({_g(f['cold_build_min_s'])}-{_g(f['cold_build_max_s'])} s)"
        ),
        "<= 5 s where issue 15 measured 7.1 s, i.e. 0.70 x",
    ),
    Row(
        "cached start (import + load the compiled paper model)",
        "bench_core",
        lambda f: f"{_g(f['cached_start_s'])} s",
        "<= 1 s",
    ),
    Row(
        "10 x 12 arm (120 links, 3960 rope divisions; looped code): cold build; RHS; RK4 step",
        "bench_scale",
        lambda f: (
            f"{_g(f['10x12_cold_build_s'])} s; {_g(f['10x12_rhs_us'], 3)} us; "
            f"{_g(f['10x12_rk4_step_us'], 3)} us"
        ),
        "build <= 15 s",
    ),
    Row(
        "RK4 step per (DOF + rope divisions): 5 x 6 paper (unrolled) / 10 x 6, 10 x 12, 20 x 6 "
        "(looped); the looped ones over the paper's (least times over the rounds)",
        "bench_scale",
        lambda f: (
            " / ".join(
                f"{_g(f[f'{arm}_rk4_step_ns_per_dof_plus_division'], 3)}"
                for arm in ("5x6", "10x6", "10x12", "20x6")
            )
            + " ns; "
            + " / ".join(
                f"{f[f'{arm}_per_element_over_reference']:.2f}" for arm in ("10x6", "10x12", "20x6")
            )
        ),
        "within 20 % of the paper's",
    ),
    Row(
        "modal analysis of the paper preset, warm cache",
        "bench_modal",
        lambda f: f"{_g(f['modal_analysis_s'])} s",
        "<= 0.5 s",
    ),
    Row(
        "measured RK4 step bound (bisection on Example 1)",
        "bench_modal",
        lambda f: f"{_g(f['measured_bound_s'])} s ({f['measured_bound_runs']} simulations)",
    ),
    Row(
        "RHS, rigid-connecting / rigid, reduced",
        "bench_variants",
        lambda f: (
            f"{_g(f['rhs_us_rigid-connecting/reduced'])} / {_g(f['rhs_us_rigid/reduced'])} us"
        ),
    ),
    Row(
        "RHS, rigid-connecting / rigid, expansion",
        "bench_variants",
        lambda f: (
            f"{_g(f['rhs_us_rigid-connecting/expansion'] / 1e3)} / "
            f"{_g(f['rhs_us_rigid/expansion'] / 1e3)} ms"
        ),
    ),
    Row(
        "Example 2 as specified (rigid, dt 0.1 s)", "bench_variants", _example2, "100 s in <= 0.1 s"
    ),
    Row(
        "Example 2 benchmark (rigid, LQR feedback in the loop, 100 s at 0.1 s): CPU, reduced "
        "/ expansion; momentum drift",
        "bench_control",
        lambda f: (
            f"{_g(f['example2_reduced_cpu_s'] * 1e3)} ms / {_g(f['example2_expansion_cpu_s'])} s"
            f"; {_g(f['example2_reduced_momentum_drift'])}"
        ),
        "<= 0.02 s (paper: 59 s)",
    ),
    Row(
        "Example 2 as the paper states it: growth rate measured / linearization",
        "bench_control",
        lambda f: (
            f"{_g(f['growth_rate_measured_per_s'], 4)} / "
            f"{_g(f['growth_rate_predicted_per_s'], 4)} 1/s"
        ),
    ),
    Row(
        "linearization of the paper model, warm cache: elastic / rigid",
        "bench_control",
        lambda f: f"{_g(f['linearize_elastic_s'] * 1e3)} / {_g(f['linearize_rigid_s'] * 1e3)} ms",
        "<= 0.5 s",
    ),
    Row(
        "plan: paper arm, tip 0.3 m off axis in 10 s (IPOPT, 20 intervals): solve; replay "
        "vs naive ramps: residual vibration, platform turn",
        "bench_plan",
        lambda f: _plan_row(f["paper"]),
        "< 60 s",
    ),
    Row(
        "rigid-connecting, 100 s at 0.9 x its RK4 bound: CPU; momentum drift (relative)",
        "bench_variants",
        lambda f: (
            f"{_g(f['rigid_connecting_cpu_s'])} s at dt = {_g(f['rigid_connecting_dt_s'], 3)} s; "
            f"{_drift(f, 'linear', 'kg m/s')}, {_drift(f, 'angular', 'N m s')}"
        ),
    ),
    Row(
        "Example 1, implicit midpoint at its largest listed step with the tip within 1e-4 m",
        "bench_variants",
        _implicit,
        "below RK4",
    ),
    Row(
        "Example 1 through fmpy.simulate_fmu vs ropearm.simulate",
        "bench_fmu",
        lambda f: (
            f"{_g(f['fmpy_simulate_fmu_s'])} s vs {_g(f['ropearm_simulate_s'])} s "
            f"({f['cosimulation_overhead_pct']:+.0f} %)"
        ),
        "overhead <= 10 %",
    ),
    Row(
        "FMU build (library cached / FMU cached)",
        "bench_fmu",
        lambda f: f"{_g(f['fmu_build_cold_s'])} s / {_g(f['fmu_build_cached_s'] * 1e3)} ms",
    ),
    Row(
        "service: status p99, 200 requests in flight, 8 jobs queued",
        "bench_service",
        None,
        "<= 100 ms",
    ),
    Row(
        "viewer: server-side frame update, paper preset, browser connected",
        "bench_web",
        _viewer,
        "<= 10 ms",
    ),
    Row(
        "sweep: modal tasks of the paper preset, 1 / 2 local workers, warm, best of 3",
        "bench_sweep",
        lambda f: (
            f"{f['tasks']} tasks: {f['warm_1_tasks_per_s']:.1f} / {f['warm_2_tasks_per_s']:.1f} "
            f"tasks/s, speed-up {f['speedup']:.2f}"
        ),
        ">= 1.7",
    ),
]


# ---------------------------------------------------------------------- running
def run_benchmark(name: str, bench: Benchmark, out: Path) -> tuple[dict | None, dict, str]:
    """(figures or None if it failed, machine, date) of one benchmark run."""
    cmd = [sys.executable, str(HERE / bench.script)]
    json_path = out / f"{name}.json"
    if bench.writes_json:
        json_path.unlink(missing_ok=True)
        cmd += ["--json", str(json_path)]
    print(f"\n=== {name}: {' '.join(cmd[1:])}", flush=True)
    date = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        print(f"{name}: timed out after {TIMEOUT_S} s; its rows are kept")
        return None, {}, date
    (out / f"{name}.log").write_text(proc.stdout + proc.stderr)
    print(proc.stdout, end="")
    if proc.returncode != 0:
        print(proc.stderr[-3000:], end="")
        print(f"{name}: exit status {proc.returncode}; its rows are kept")
        return None, {}, date
    machine = {}
    m = re.search(r"^machine: (.*)$", proc.stdout, re.M)
    if m:
        machine = dict(kv.split("=", 1) for kv in m.group(1).split(", ") if "=" in kv)
    if bench.writes_json:
        return json_figures(json_path, machine, date)
    try:
        return bench.parse(proc.stdout), machine, date
    except KeyError as exc:
        print(f"{name}: could not read its figures ({exc}); its rows are kept")
        return None, machine, date


def json_figures(path: Path, machine: dict, date: str) -> tuple[dict, dict, str]:
    """(figures, machine, date) of the JSON file a benchmark wrote (``machine`` and ``date``:
    the values to use where the file has none)."""
    doc = json.loads(path.read_text())
    figures = dict(doc["figures"], _notes=doc.get("notes", []))
    return figures, doc.get("machine", machine), doc.get("date", date)


def read_benchmark(name: str, folder: Path) -> tuple[dict | None, dict, str]:
    """(figures, machine, date) of a run kept in ``folder`` (an earlier ``--out``): the
    JSON file a benchmark wrote, not run again (None if there is none)."""
    path = folder / f"{name}.json"
    if not path.is_file():
        print(f"\n=== {name}: no {path}; its rows are kept")
        return None, {}, ""
    print(f"\n=== {name}: figures read from {path}")
    return json_figures(path, {}, "")


# ---------------------------------------------------------------------- the table
def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split(" | ")]


def _key(label: str) -> str:
    """A row's label without the benchmark named in it (older tables named it there)."""
    return re.sub(r"\s*\(`benchmarks/[^`]+`\)", "", label).strip()


def previous_rows(block: str) -> dict[str, list[str]]:
    """label key -> [label, value, target, source] of the table in ``block``."""
    rows = {}
    for line in block.splitlines():
        if not line.startswith("| ") or line.startswith("| figure ") or line.startswith("|---"):
            continue
        cells = _cells(line)
        bench = re.search(r"`benchmarks/([^`]+)\.py`", line)
        source = cells[3] if len(cells) > 3 else (
            f"`{bench.group(1)}.py`, date not recorded" if bench else "date not recorded"
        )  # fmt: skip
        rows[_key(cells[0])] = [_key(cells[0]), cells[1], cells[2], source]
    return rows


def machine_text(m: dict) -> str:
    return (
        f"{m.get('cpu', '?')}, {m.get('cores', '?')} cores, {m.get('os', '?')}, "
        f"C compiler `{m.get('cc', '?')}`, "
        f"Python {m.get('python', '?')}, numpy {m.get('numpy', '?')}, "
        f"CasADi {m.get('casadi', '?')}, Pinocchio {m.get('pinocchio', '?')}"
    )


def render(rows: list[list[str]], machine: dict, date: str, kept: list[str]) -> str:
    lines = [
        BEGIN,
        "<!-- generated by `python benchmarks/figures.py`: change the script, not this table -->",
        "",
        f"Regenerated with `python benchmarks/figures.py` on {date[:10]} on {machine_text(machine)}"
        "; every figure is a median of its benchmark's repeats unless the row says otherwise. "
        "The machine is a shared virtual machine whose speed moves by tens of percent from "
        "minute to minute, and rows of different runs were measured at different speeds: "
        "compare the ratios within a row (timed in turn), not absolute times across rows.",
    ]
    if kept:
        lines[-1] += (
            " Rows not re-measured in this run, kept from an earlier one: those of "
            + "; ".join(kept)
            + "."
        )
    lines += ["", "| figure | ropearm | target | measured by |", "|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines.append(END)
    return "\n".join(lines)


def split_readme() -> tuple[str, str, str]:
    """README.md as (text before the table, the table's block, text after it)."""
    text = README.read_text()
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise SystemExit(f"{README}: needs one {BEGIN} ... {END} block")
    head, rest = text.split(BEGIN)
    block, tail = rest.split(END)
    return head, block, tail


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="skip the benchmarks over ~3 minutes")
    ap.add_argument("--only", nargs="+", choices=sorted(BENCHMARKS), help="run only these")
    ap.add_argument("--out", type=Path, help="keep the JSON files and logs in this folder")
    ap.add_argument("--dry-run", action="store_true", help="print the table, leave README.md")
    ap.add_argument(
        "--from",
        dest="from_dir",
        type=Path,
        help="read the JSON files of an earlier --out folder instead of running",
    )
    args = ap.parse_args()

    _, block, _ = split_readme()
    before = previous_rows(block)

    out = args.out or Path(tempfile.mkdtemp(prefix="ropearm-figures-"))
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, tuple[dict, str]] = {}
    machine: dict = {}
    for name, bench in BENCHMARKS.items():
        if not bench.run_here or (args.only and name not in args.only):
            continue
        if args.quick and bench.slow:
            print(f"\n=== {name}: skipped (--quick); its rows are kept")
            continue
        if args.from_dir is not None:
            figures, m, date = read_benchmark(name, args.from_dir)
        else:
            figures, m, date = run_benchmark(name, bench, out)
        machine = machine or m
        if figures is not None:
            results[name] = (figures, date)

    rows, kept = [], []
    for row in ROWS:
        value = None
        if row.bench in results and row.value is not None:
            figures, date = results[row.bench]
            try:
                value = row.value(figures)
                source = f"`{row.bench}.py`, {date[:10]}"
            except (KeyError, TypeError) as exc:
                print(f"{row.label}: figure missing from {row.bench} ({exc!r}); kept")
        if value is None:
            old = before.get(_key(row.label))
            if old is None:
                value, source = "not measured yet", f"`{row.bench}.py`"
            else:
                value, source = old[1], old[3]
                if "bench_" not in source:
                    source = f"`{row.bench}.py`, {source}"
            if source not in kept:
                kept.append(source)
        rows.append([row.label, value, row.target, source])
    today = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    table = render(rows, machine or machine_info(), today, kept)
    print("\n" + table)
    if args.dry_run:
        return
    head, _, tail = split_readme()  # read again: others may have edited README.md meanwhile
    tmp = README.with_name(README.name + ".figures.tmp")
    tmp.write_text(head + table + tail)
    os.replace(tmp, README)
    print(f"\nwrote the table to {README} (JSON files and logs in {out})")


if __name__ == "__main__":
    main()
