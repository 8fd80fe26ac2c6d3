"""Command-line interface: simulate, modal, stability, report, preset, build."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from pathlib import Path
from typing import Any

from ..enums import (
    CODEGEN_CHOICES,
    EXPLICIT_METHODS,
    FMI_VERSIONS,
    FMU_METHOD_NAMES,
    FORMULATIONS,
    MODAL_VARIANTS,
    RATE_INPUTS,
    SIMULATION_METHODS,
    VARIANTS,
)
from ..model.errors import ModelError


def _one_of(names: tuple[str, ...], default: str) -> str:
    """``a, b (default) or c``: the help text of a list of choices."""
    shown = [f"{n} (default)" if n == default else n for n in names]
    return ", ".join(shown[:-1]) + " or " + shown[-1]


def print_json(obj: Any) -> None:
    from ..sim.result import json_safe

    print(json.dumps(json_safe(obj), indent=2))


def print_summary(summary: dict[str, Any], as_json: bool) -> None:
    """One JSON object, or a line per figure."""
    if as_json:
        print_json(summary)
        return
    for key, value in summary.items():
        print(f"{key:32s} {value}")


def _load_json(path: str, what: str) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except OSError as exc:
        raise ModelError(what, f"cannot read {path!r}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise ModelError(what, f"{path!r} is not valid JSON: {exc}") from exc


def model_choice(args: argparse.Namespace) -> dict[str, Any]:
    """``preset`` or ``model`` of a job from ``--preset`` / ``--model FILE.json``."""
    codegen = {"codegen": args.codegen} if getattr(args, "codegen", "auto") != "auto" else {}
    if getattr(args, "model", None):
        return {"model": _load_json(args.model, "--model"), **codegen}
    return {"preset": args.preset, **codegen}


def run_job(kind: str, fields: dict[str, Any], args: argparse.Namespace, **kwargs: Any):
    """Parse, check and run a job through the job core, with a progress bar per stage."""
    from .. import jobs
    from .progress import ProgressBar

    job = jobs.parse(kind, fields)
    bars: dict[str, ProgressBar] = {}
    enabled = None if not args.no_progress else False

    def progress(stage: str, fraction: float, done: float | None) -> None:
        group = stage.split(":")[0]
        if group not in bars:
            for bar in bars.values():
                bar.close()
            bars[group] = ProgressBar(STAGE_LABELS.get(group, group), enabled=enabled)
        text = f"t = {done:.4g} s" if group == "simulate" and done is not None else stage
        bars[group](fraction, text)

    try:
        return jobs.run(job, progress=progress, **kwargs)
    finally:
        for bar in bars.values():
            bar.close()


STAGE_LABELS = {
    "build": "building",
    "simulate": "simulating",
    "fmu": "building FMU",
    "plan": "planning (IPOPT)",
    "replay": "replaying",
}


def simulation_fields(args: argparse.Namespace) -> dict[str, Any]:
    """The simulation job of ``ropearm simulate``'s options (an example's defaults under
    the options given)."""
    from ..examples import example_fields

    fields: dict[str, Any] = {
        **model_choice(args),
        "variant": args.variant,
        "formulation": args.formulation,
        "method": args.method,
        "dt": args.dt,
        "t_end": args.t_end,
        "decimation": args.decimation,
    }
    if args.initial_state:
        fields["initial_state"] = _load_json(args.initial_state, "--initial-state")
    if args.inputs:
        from ..plan.files import plan_inputs

        fields["inputs"] = plan_inputs(_load_json(args.inputs, "--inputs"))
    if args.controller:
        law = _load_json(args.controller, "--controller")
        fields["inputs"] = {**fields.get("inputs", {}), "feedback": law}
    description = None
    if args.example == "2" and "inputs" not in fields:
        from .. import jobs

        description = jobs.description_of(jobs.parse("simulation", model_choice(args)))
    return example_fields(args.example or "1", description, fields)


def cmd_simulate(args: argparse.Namespace) -> int:
    from .. import examples, jobs

    fields = simulation_fields(args)
    outcome = run_job("simulation", fields, args)
    result = outcome.value
    if args.out:
        result.save(args.out)
    if args.csv:
        result.to_csv(args.csv)
    open_loop = args.example == "2-open-loop"
    if args.example:
        job = jobs.parse("simulation", fields)
        summary = examples.example_summary(args.example, job, result, outcome.summary)
    else:
        summary = dict(outcome.summary)
    print_summary(summary, args.json)
    if open_loop:  # it diverges by design: the growth rate is the result
        print(
            "ropearm simulate: Example 2 as the paper states it (constant motor tensions) "
            f"buckles: growth rate {summary['growth_rate_measured_per_s']:.4g} 1/s measured, "
            f"{summary['growth_rate_predicted_per_s']:.4g} 1/s from the linearization",
            file=sys.stderr,
        )
        return 0
    if not outcome.ok:
        print(f"ropearm simulate: {outcome.message}", file=sys.stderr)
        return 3
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    """``ropearm plan SPEC.json --out plan.json``: plan, replay, write the plan's files."""
    from ..plan.files import save_outcome

    spec = _load_json(args.spec, "SPEC")
    if not isinstance(spec, dict):
        raise ModelError("SPEC", "must be a JSON object (the fields of a plan job)")
    outcome = run_job("plan", spec, args)
    paths = save_outcome(outcome.value, Path(args.out).parent, plan_name=Path(args.out).name)
    files = ", ".join(str(p) for p in paths.values())
    print_summary(outcome.summary if args.json else {**outcome.summary, "files": files}, args.json)
    if not outcome.ok:
        print(f"ropearm plan: {outcome.message}", file=sys.stderr)
        return 3
    return 0


def cmd_preset(args: argparse.Namespace) -> int:
    from ..model.presets import PRESETS, preset

    if args.action == "list":
        for name in sorted(PRESETS):
            desc = preset(name)
            print(
                f"{name:13s} {desc.n_links} links, {len(desc.groups)} groups, "
                f"{desc.n_ropes} ropes: {desc.description}"
            )
        return 0
    if not args.name:
        raise ModelError("NAME", f"give a preset name, one of {sorted(PRESETS)}")
    desc = preset(args.name)
    if args.json:
        print(desc.to_json())
    else:
        print(f"{desc.name}: {desc.description}")
        print(
            f"  {desc.n_links} links in {len(desc.groups)} groups, {desc.n_ropes} ropes, "
            f"{2 * desc.n_links} joint angles"
        )
        for o in desc.obstacles:
            at = ", ".join(f"{v:g}" for v in o.position_m)
            print(f"  obstacle {o.name}: {o.shape}, {o.frame}-fixed at ({at}) m")
        print("  (use --json for the full description)")
    return 0


def cmd_build(args: argparse.Namespace) -> int:
    from .. import jobs
    from .progress import ProgressBar

    bar = ProgressBar("building", enabled=None if not args.no_progress else False)
    try:
        model = jobs.build_model(
            jobs.parse("simulation", model_choice(args)),
            progress=lambda stage, f, _done: bar(f, stage),
        )
    finally:
        bar.close()
    print_json(
        {
            "library": str(model.built.path),
            "key": model.built.key,
            "topology": model.topology.to_dict(),
            "meta": model.built.meta,
        }
    )
    return 0


def cmd_modal(args: argparse.Namespace) -> int:
    fields = {
        **model_choice(args),
        "variant": args.variant,
        "kc_scale": args.kc_scale,
        "kd_scale": args.kd_scale,
        "exact": args.exact,
    }
    res = run_job("modal", fields, args).value
    if args.json:
        print_json(res.summary())
        return 0
    f = res.frequencies_hz
    nz = res.n_zero_modes
    print(
        f"{args.model or args.preset}: {res.variant}"
        f"{' (exact linearization)' if args.exact else ''}, "
        f"{f.size} coordinates, {nz} zero-frequency modes "
        f"({res.n_rigid_body_modes} rigid-body)"
    )
    print("lowest nonzero (Hz): " + ", ".join(f"{v:.4g}" for v in f[nz : nz + 10]))
    print("highest (Hz):        " + ", ".join(f"{v:.4g}" for v in f[-10:]))
    print(f"f_max = {res.f_max_hz:.6g} Hz, equilibrium residual {res.equilibrium_residual:.3g}")
    if res.reduced is not None:
        print(
            f"exactly constrained (reduced to {res.reduced.frequencies_hz.size} "
            f"coordinates): f_max = {res.reduced.f_max_hz:.6g} Hz"
        )
    return 0


def cmd_stability(args: argparse.Namespace) -> int:
    fields = {
        **model_choice(args),
        "method": args.method,
        "measure": args.measure,
        "variant": args.variant,
    }
    outcome = run_job("stability", fields, args)
    summary = outcome.summary
    if args.json:
        print_json(summary)
    else:
        for key in ("method", "beta_imag", "f_max_hz", "predicted_dt_max_s", "measured_dt_max_s"):
            print(f"{key:22s} {summary[key]}")
    if not outcome.ok:
        print(f"ropearm stability: {outcome.message}", file=sys.stderr)
        return 3
    return 0


def cmd_fmu(args: argparse.Namespace) -> int:
    fields = {
        **model_choice(args),
        "variant": args.variant,
        "formulation": args.formulation,
        "fmi": args.fmi,
        "method": args.method,
        "internal_step": args.internal_step,
        "friction": not args.no_friction,
    }
    print_json(run_job("fmu", fields, args, out=args.out).summary)
    return 0


def cmd_linearize(args: argparse.Namespace) -> int:
    fields: dict[str, Any] = {
        **model_choice(args),
        "variant": args.variant,
        "formulation": args.formulation,
        "rate_inputs": args.rate_inputs,
        "reduce": args.reduce,
    }
    if args.outputs:
        fields["outputs"] = [o.strip() for o in args.outputs.split(",") if o.strip()]
    if args.out:
        from ..linearize import FORMATS

        if Path(args.out).suffix.lower() not in FORMATS:
            raise ModelError("--out", f"must end in one of {list(FORMATS)}, got {args.out!r}")
    outcome = run_job("linearize", fields, args)
    ss = outcome.value
    if args.out:
        ss.save(args.out)
    summary = {k: v for k, v in outcome.summary.items() if k != "state_space"}
    summary["out"] = args.out
    if args.json:
        print_json(summary)
    else:
        for key in ("variant", "formulation", "n_states", "n_inputs", "n_outputs", "n_unstable"):
            print(f"{key:26s} {summary[key]}")
        print(f"{'max_real_eigenvalue_per_s':26s} {summary['max_real_eigenvalue_per_s']:.6g}")
        if args.out:
            print(f"{'written':26s} {args.out}")
    return 0


def job_spec(text: str | None) -> dict[str, Any]:
    """The fields of ``ropearm job``'s SPEC: JSON text, or a JSON file's path (none: {})."""
    if text is None:
        return {}
    stripped = text.strip()
    spec = json.loads(stripped) if stripped.startswith("{") else _load_json(text, "SPEC")
    if not isinstance(spec, dict):
        raise ModelError("SPEC", "must be a JSON object (the fields of the job)")
    return spec


def cmd_job(args: argparse.Namespace) -> int:
    """``ropearm job KIND [SPEC] [--out PATH]``: a job of any registered kind, its spec as
    JSON; ``--out`` is where its result goes (as the service keeps it)."""
    from .. import jobs

    kind = jobs.registry.get(args.kind)
    try:
        fields = job_spec(args.spec)
    except json.JSONDecodeError as exc:
        raise ModelError("SPEC", f"is not valid JSON: {exc}") from None
    out = Path(args.out) if args.out else None
    if out is None and kind.result.written_by_run:
        raise ModelError("--out", f"a {kind.name} job writes its result: give its path")
    outcome = run_job(kind.name, fields, args, out=out if kind.result.written_by_run else None)
    if out is not None and kind.result.write is not None:
        kind.result.write(outcome, out)
    print_summary(outcome.summary, args.json)
    if out is not None:
        print(f"ropearm job: wrote {out}", file=sys.stderr)
    if not outcome.ok:
        print(f"ropearm job: {outcome.message}", file=sys.stderr)
        return 3
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from ..report import write_report

    path = write_report(Path(args.out))
    print(f"wrote {path}")
    return 0


def export_fields(args: argparse.Namespace) -> dict[str, Any]:
    """``preset`` or ``model`` of ``ropearm export``: the positional MODEL (a preset name, or
    a model JSON file when it names an existing file or ends in .json), else ``--preset`` /
    ``--model`` as the other subcommands take them (default: paper)."""
    source = args.source
    if source is None:
        return model_choice(args) if (args.model or args.preset) else {"preset": "paper"}
    if source.lower().endswith(".json") or Path(source).is_file():
        return {"model": _load_json(source, "MODEL")}
    return {"preset": source}


def cmd_export(args: argparse.Namespace) -> int:
    from .. import export, jobs

    if args.format not in export.FORMATS:
        raise ModelError("--format", f"must be one of {list(export.FORMATS)}, got {args.format!r}")
    options = {}
    if args.timestep is not None:
        if args.format != "mjcf":
            raise ModelError("--timestep", "applies to --format mjcf only")
        if not args.timestep > 0.0:
            raise ModelError("--timestep", f"must be > 0, got {args.timestep!r}")
        options["timestep_s"] = args.timestep
    desc = jobs.description_of(jobs.parse("simulation", export_fields(args)))
    try:
        path = export.write(desc, args.format, args.out, **options)
    except OSError as exc:
        raise ModelError("--out", f"cannot write {args.out!r}: {exc.strerror}") from exc
    for note in export.approximations(desc) if args.format == "mjcf" else []:
        print(f"ropearm export: approximation: {note}", file=sys.stderr)
    print(f"wrote {path} ({export.FORMATS[args.format]}, model {desc.name!r})")
    return 0


# subcommands with a parser of their own: name -> (module with main(argv), help)
DELEGATED = {
    "serve": ("ropearm.service.server", "run the HTTP API and the browser viewer"),
    "view": ("ropearm.web", "browser viewer of a saved run or plan: 3D playback, modes, plots"),
}


def parser() -> argparse.ArgumentParser:
    from .. import __version__

    p = argparse.ArgumentParser(prog="ropearm", description=__doc__)
    p.add_argument("--version", action="version", version=f"ropearm {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def model_args(sp: argparse.ArgumentParser) -> None:
        g = sp.add_mutually_exclusive_group()
        g.add_argument("--preset", default="paper", help="preset name (default: paper)")
        g.add_argument("--model", metavar="FILE.json", help="model description file")
        sp.add_argument(
            "--codegen",
            choices=list(CODEGEN_CHOICES),
            default="auto",
            help="generated code: unrolled, looped or by size (default: auto; docs/codegen.md)",
        )
        sp.add_argument("--no-progress", action="store_true", help="no progress bar")

    s = sub.add_parser("simulate", help="run a fixed-step simulation in compiled code")
    model_args(s)
    s.add_argument(
        "--example",
        choices=["1", "2", "2-open-loop"],
        help="1: Numerical Example 1 (elastic, 1 s, dt 3e-4 s; the default); 2: Numerical "
        "Example 2, the benchmark (rigid, motor tensions T0 + an LQR feedback of the group "
        "bending, 100 s, dt 0.1 s); 2-open-loop: Example 2 as the paper states it "
        "(constant tensions T0: the arm buckles; prints the growth rate measured and "
        "predicted)",
    )
    s.add_argument(
        "--variant",
        choices=list(VARIANTS),
        help="model variant (default: elastic; rigid for --example 2)",
    )
    s.add_argument(
        "--formulation",
        choices=list(FORMULATIONS),
        help="of the rigid variants: exact reduction (default) or multipliers",
    )
    s.add_argument("--dt", type=float, help="step (s); default 3e-4, 0.1 for --example 2")
    s.add_argument("--t-end", type=float, help="simulated time (s); default 1, 100 for --example 2")
    s.add_argument("--method", default="rk4", help=_one_of(SIMULATION_METHODS, "rk4"))
    s.add_argument("--decimation", type=int, help="keep every N-th step (10; 1 for the examples 2)")
    s.add_argument("--initial-state", metavar="FILE.json", help="initial state fields")
    s.add_argument("--inputs", metavar="FILE.json", help="input signals (drive laws, wrenches)")
    s.add_argument(
        "--controller",
        metavar="LAW.json",
        help="a feedback law (the inputs' 'feedback' entry: sensors, gain, period_s, ...)",
    )
    s.add_argument("--out", metavar="RUN.npz", help="save the result (.npz with metadata)")
    s.add_argument("--csv", metavar="RUN.csv", help="export the result as CSV")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("modal", help="natural frequencies and mode shapes (paper Sec. 3)")
    model_args(s)
    s.add_argument("--variant", default="elastic", choices=list(MODAL_VARIANTS))
    s.add_argument("--kc-scale", type=float, default=1.0, help="factor on K_cv (1)")
    s.add_argument("--kd-scale", type=float, default=1.0, help="factor on K_dv (1)")
    s.add_argument(
        "--exact",
        action="store_true",
        help="exact linearization of the dynamics instead of the paper's K_v",
    )
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_modal)

    s = sub.add_parser("stability", help="explicit Runge-Kutta step bound (paper Sec. 4)")
    model_args(s)
    s.add_argument("--method", default="rk4", help=_one_of(EXPLICIT_METHODS, "rk4"))
    s.add_argument("--variant", default="elastic", choices=list(MODAL_VARIANTS))
    s.add_argument(
        "--measure",
        action="store_true",
        help="also bisect the step on simulations of Numerical Example 1",
    )
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_stability)

    s = sub.add_parser("fmu", help="build an FMI 2.0 / 3.0 co-simulation FMU")
    s.add_argument("action", choices=["build"])
    model_args(s)
    s.add_argument("--variant", default="elastic", choices=list(VARIANTS))
    s.add_argument("--formulation", choices=list(FORMULATIONS))
    s.add_argument("--fmi", type=int, default=2, choices=list(FMI_VERSIONS))
    s.add_argument(
        "--method",
        default="rk4",
        choices=list(FMU_METHOD_NAMES),
        help="the FMU's default integration method (implicit: implicit-midpoint)",
    )
    s.add_argument(
        "--internal-step",
        type=float,
        help="internal step (s); default: the largest 1 ms / n <= 0.9 x RK4 bound",
    )
    s.add_argument(
        "--no-friction",
        action="store_true",
        help="leave the capstan terms out (faster; friction not tunable)",
    )
    s.add_argument("-o", "--out", required=True, metavar="OUT.fmu")
    s.set_defaults(func=cmd_fmu)

    s = sub.add_parser("linearize", help="exact linear state space (A, B, C, D), by AD")
    model_args(s)
    s.add_argument("--variant", default="elastic", choices=list(VARIANTS))
    s.add_argument("--formulation", choices=list(FORMULATIONS))
    s.add_argument(
        "--outputs",
        help="comma-separated output names (default: group_bending,group_bending_rate,"
        "tip_position)",
    )
    s.add_argument("--rate-inputs", default="tied", choices=list(RATE_INPUTS))
    s.add_argument("--reduce", action="store_true", help="expansion: constraint manifold only")
    s.add_argument("--out", metavar="SS.mat", help="save as .mat, .npz or .json")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_linearize)

    s = sub.add_parser(
        "plan", help="plan a manoeuvre with IPOPT and replay it beside the naive schedule"
    )
    s.add_argument("spec", metavar="SPEC.json", help="the plan job (docs/planning.md)")
    s.add_argument(
        "-o",
        "--out",
        default="plan.json",
        metavar="PLAN.json",
        help="the plan document; the replays and fmu_inputs.csv go beside it (plan.json)",
    )
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_plan)

    s = sub.add_parser("export", help="export the model as MuJoCo MJCF or URDF")
    g = s.add_mutually_exclusive_group()
    g.add_argument(
        "source", nargs="?", metavar="MODEL", help="preset name or model JSON file (paper)"
    )
    g.add_argument("--preset", help="preset name (as MODEL)")
    g.add_argument("--model", metavar="FILE.json", help="model description file (as MODEL)")
    s.add_argument("--format", required=True, metavar="{mjcf,urdf}", help="mjcf or urdf")
    s.add_argument("-o", "--out", required=True, metavar="FILE", help="output file")
    s.add_argument(
        "--timestep", type=float, help="MJCF: the RK4 step of <option> (s; default 3e-4)"
    )
    s.set_defaults(func=cmd_export)

    s = sub.add_parser(
        "job",
        help="run a job of any kind (the service's body as JSON; kinds of one's own too)",
        description="Run a job of any registered kind through the job core: its spec is the "
        "service's request body of that kind. Kinds of one's own: modules named in "
        "ROPEARM_JOB_KINDS (docs/architecture.md).",
    )
    s.add_argument("kind", metavar="KIND", help="the job's kind (simulation, modal, ...)")
    s.add_argument("spec", nargs="?", metavar="SPEC", help="the job as JSON text or a JSON file")
    s.add_argument("-o", "--out", metavar="PATH", help="where the result goes")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_job)

    for name, (_, text) in DELEGATED.items():
        sub.add_parser(name, help=f"{text} (see `ropearm {name} --help`)", add_help=False)

    s = sub.add_parser("report", help="regenerate the reproduction report and its figures")
    s.add_argument("--out", default="docs/reproduction.md", help="docs/reproduction.md")
    s.set_defaults(func=cmd_report)

    s = sub.add_parser("preset", help="list or show presets")
    s.add_argument("action", choices=["list", "show"])
    s.add_argument("name", nargs="?")
    s.add_argument("--json", action="store_true", help="print the full model description")
    s.set_defaults(func=cmd_preset)

    s = sub.add_parser("build", help="generate and compile (or find in the cache) a model")
    model_args(s)
    s.set_defaults(func=cmd_build)

    from ..sweep.cli import register_cli as register_sweep

    register_sweep(sub)
    return p


def load_job_kinds() -> None:
    """The job kinds of one's own that ``ROPEARM_JOB_KINDS`` names (the built-in kinds come
    with the job core)."""
    if os.environ.get("ROPEARM_JOB_KINDS"):
        from ..jobs import registry

        registry.load_plugins()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] and argv[0] in DELEGATED:
        module = importlib.import_module(DELEGATED[argv[0]][0])
        return int(module.main(argv[1:]) or 0)
    args = parser().parse_args(argv)
    try:
        load_job_kinds()
        return int(args.func(args) or 0)
    except ModelError as exc:
        print(f"ropearm: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as exc:
        print(f"ropearm: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
