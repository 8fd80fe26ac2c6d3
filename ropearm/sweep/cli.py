"""``ropearm sweep``: run a parameter study from a spec file or a shipped study.

Usable as a subcommand of ``ropearm`` (:func:`register_cli`) and on its own as
``python -m ropearm.sweep`` (:func:`main`). Exit status: 0 every task has a row and none
failed; 1 every task has a row, some failed or were invalid; 2 a bad spec or option (the
message names the field); 3 the sweep stopped early (``--max-tasks``, interrupted): run
again with ``--resume``; 130 interrupted by Ctrl-C (also ``--resume``).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from typing import Any

from ..model.errors import ModelError

HELP = "run a parameter study (grid, zip or random) on Dask, local by default"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``ropearm sweep``."""
    p.add_argument("spec", nargs="?", metavar="SPEC.json", help="the sweep spec file")
    p.add_argument("--study", help="a shipped study instead of SPEC.json (see --list-studies)")
    p.add_argument("--list-studies", action="store_true", help="list the shipped studies")
    p.add_argument("--out", metavar="DIR", help="output directory (journal, tables, plot)")
    p.add_argument("--preset", help="run the base job on this preset instead (for example small)")
    ex = p.add_mutually_exclusive_group()
    ex.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="submit to this Dask scheduler (tcp://HOST:PORT) instead of a local cluster",
    )
    ex.add_argument("--serial", action="store_true", help="run the tasks in this process")
    p.add_argument(
        "--workers", type=int, help="worker processes of the local cluster (default: CPUs)"
    )
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    p.add_argument(
        "--retry-failed", action="store_true", help="with --resume: run failed tasks again"
    )
    p.add_argument("--overwrite", action="store_true", help="discard the results in --out")
    p.add_argument("--max-tasks", type=int, metavar="N", help="run at most N tasks, then stop")
    p.add_argument("--batch-size", type=int, metavar="N", help="tasks per Dask task (auto)")
    p.add_argument("--retries", type=int, metavar="N", help="retries of a failed task (spec: 2)")
    p.add_argument("--plot", action="store_true", help="write DIR/plot.png (matplotlib)")
    p.add_argument(
        "--check", action="store_true", help="validate the spec and print the plan; run nothing"
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def register_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``sweep`` to the ``ropearm`` command's subparsers; it runs :func:`cmd_sweep`."""
    s = subparsers.add_parser("sweep", help=HELP, description=HELP)
    add_arguments(s)
    s.set_defaults(func=cmd_sweep)
    return s


def _spec_dict(args: argparse.Namespace) -> dict:
    from .study import load_study, with_preset

    if args.study and args.spec:
        raise ModelError("SPEC.json", "give either SPEC.json or --study, not both")
    if args.study:
        return load_study(args.study, preset=args.preset)
    if not args.spec:
        raise ModelError("SPEC.json", "give a spec file or --study NAME (see --list-studies)")
    try:
        data = json.loads(Path(args.spec).read_text())
    except OSError as exc:
        raise ModelError("SPEC.json", f"cannot read {args.spec!r}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ModelError("SPEC.json", f"{args.spec!r} is not valid JSON: {exc}") from None
    if args.preset and isinstance(data, dict):
        data = with_preset(data, args.preset)
    return data


def _print(obj: Any) -> None:
    from ..sim.result import json_safe

    print(json.dumps(json_safe(obj), indent=2))


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run ``ropearm sweep``; the exit status (see the module docstring)."""
    from ..cli.progress import ProgressBar
    from .spec import load_spec
    from .study import list_studies, plot_sweep

    if args.list_studies:
        for name, text in list_studies().items():
            print(f"{name:24s} {text}")
        return 0
    spec = load_spec(_spec_dict(args))
    if args.check:
        plan = {
            "name": spec.name,
            "kind": spec.kind,
            "mode": spec.mode,
            "tasks": spec.n_tasks,
            "duplicates_dropped": spec.duplicates,
            "columns": spec.columns,
            "digest": spec.digest,
        }
        if args.json:
            _print(plan)
        else:
            for k, v in plan.items():
                print(f"{k:20s} {v}")
        return 0
    if not args.out:
        raise ModelError("--out", "give the output directory")
    if args.retry_failed and not args.resume:
        raise ModelError("--retry-failed", "goes with --resume")
    from .runner import run_sweep

    bar = ProgressBar("sweep", enabled=False if args.no_progress or args.json else None)
    previous = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):  # shut the cluster down as on Ctrl-C
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    try:
        result = run_sweep(
            spec,
            args.out,
            scheduler="serial" if args.serial else args.scheduler,
            workers=args.workers,
            resume=args.resume,
            overwrite=args.overwrite,
            retry_failed=args.retry_failed,
            progress=lambda done, total: bar(done / total if total else 1.0, f"{done}/{total}"),
            max_tasks=args.max_tasks,
            batch_size=args.batch_size,
            retries=args.retries,
        )
    except RuntimeError as exc:  # lost the cluster: the journal keeps what is done
        bar.close()
        print(f"ropearm sweep: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        bar.close()
        print(
            f"ropearm sweep: interrupted; the finished rows are in {args.out}/journal.jsonl: "
            "run again with --resume",
            file=sys.stderr,
        )
        return 130
    finally:
        bar.close()
        signal.signal(signal.SIGTERM, previous)
    plot = str(plot_sweep(args.out)) if args.plot else None
    c = result.counts
    if args.json:
        _print({**result.to_dict(), "plot": plot})
    else:
        print(
            f"{spec.name}: {result.total} tasks, {c['succeeded']} succeeded, "
            f"{c['diverged']} diverged, {c['invalid']} invalid, {c['failed']} failed, "
            f"{c['pending']} pending; ran {result.executed} ({result.resumed} done before) "
            f"in {result.wall_s:.1f} s on {result.executor}"
        )
        print("table: " + ", ".join(str(p) for p in result.tables))
        if plot:
            print(f"plot: {plot}")
    if not result.complete:
        print(
            f"ropearm sweep: {c['pending']} tasks not run yet: run again with --resume",
            file=sys.stderr,
        )
        return 3
    return 1 if c["failed"] or c["invalid"] else 0


def main(argv: list[str] | None = None) -> int:
    """``python -m ropearm.sweep``: the same options as ``ropearm sweep``."""
    p = argparse.ArgumentParser(prog="ropearm sweep", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        return cmd_sweep(args)
    except (ModelError, ValueError, TypeError) as exc:
        print(f"ropearm sweep: error: {exc}", file=sys.stderr)
        return 2
