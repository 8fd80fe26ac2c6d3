"""``simulate``: fixed-step explicit Runge-Kutta runs in compiled code.

Python hands the C loop one chunk of output samples at a time (about 20 000 steps), so it is
called once per chunk, never per right-hand-side evaluation; between chunks it reports
progress.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .._version import __version__
from ..codegen.contract import STATUS_TEXT, LoopStatus
from ..compiled import Model
from ..enums import IMPLICIT_METHODS, SIMULATION_METHODS
from ..model import checks as ck
from ..model.errors import ModelError
from .feedback import FeedbackLaw
from .result import SimulationResult
from .signals import InputSchedule
from .state import check_state, example1_state
from .tableaux import tableau

CHUNK_STEPS = 20000
ProgressFn = Callable[[float, float], None]  # (fraction done, simulated time s)

# the C loop's status codes and texts: one definition, in codegen/csrc/ropearm_loop.h
_STATUS_TEXT = STATUS_TEXT
_FAILED = (LoopStatus.BADSIGNAL, LoopStatus.NOMEM)  # errors: raised
_DIVERGED = (LoopStatus.NONFINITE, LoopStatus.ENERGY)  # the run diverged: a result

# the methods: one definition, in ropearm/enums.py
METHODS = SIMULATION_METHODS


def simulate(
    model: Model,
    x0: Any = None,
    *,
    t_end: float,
    dt: float,
    inputs: InputSchedule | dict | None = None,
    decimation: int = 1,
    method: str = "rk4",
    energy_limit_factor: float = 1e3,
    newton_rtol: float = 1e-10,
    newton_atol: float = 1e-10,
    progress: ProgressFn | None = None,
    snapshot: Callable[[SimulationResult], None] | None = None,
    snapshot_every_s: float = 2.0,
) -> SimulationResult:
    """Integrate ``model`` from ``x0`` (default: Numerical Example 1's state) to ``t_end`` (s).

    ``dt`` is the fixed step (s); when ``t_end`` is not a whole number of steps the last step
    is shortened to end exactly at ``t_end``. Every ``decimation``-th step is kept (and
    the last one). ``method`` is an explicit Runge-Kutta method of ``ropearm.sim.tableaux``
    (``euler``, ``rk2``, ``rk3``, ``rk4``) or ``implicit-midpoint`` (A-stable, symmetric, for
    steps far above the explicit stability bound; Newton on the generated Jacobian with
    ``|dx_i| <= newton_atol + newton_rtol |x_i|``, compiled with the Jacobian on first use).
    ``snapshot``, when given, receives the result so far (metadata ``partial: true``) at most
    every ``snapshot_every_s`` seconds of wall time, between chunks of the compiled loop (a
    service job writes it for viewers of a running job).
    The run stops early when the state stops being finite or the total energy exceeds
    ``energy_limit_factor`` times its initial value (at least 1 J), and the result says so.
    ``inputs`` may hold a ``"feedback"`` law on the drive (``ropearm.sim.feedback``),
    evaluated in the compiled loop; the commanded drive of every sample (open loop: the drive
    signals) is ``result.drive_command`` (n_samples x n_ropes; m, or N for ``rigid``).
    """
    if not isinstance(model, Model):
        raise TypeError("model: must be a ropearm Model")
    t_end = ck.number("t_end", t_end, lo=0.0, lo_open=True, hi=1e7)
    dt = ck.number("dt", dt, lo=0.0, lo_open=True, hi=t_end)
    decimation = ck.integer("decimation", decimation, lo=1, hi=10**9)
    energy_limit_factor = ck.number(
        "energy_limit_factor", energy_limit_factor, lo=1.0, lo_open=True
    )
    n_steps = math.floor(t_end / dt * (1.0 + 1e-12))
    last_dt = t_end - n_steps * dt
    if last_dt <= 1e-9 * dt:
        last_dt = 0.0
    if method not in METHODS:
        raise ModelError("method", f"must be one of {list(METHODS)}, got {method!r}")
    implicit = method in IMPLICIT_METHODS
    if implicit:
        newton_rtol = ck.number("newton_rtol", newton_rtol, lo=1e-15, hi=1e-2)
        newton_atol = ck.number("newton_atol", newton_atol, lo=0.0, hi=1.0)
        model = model.with_jacobian()
    else:
        tab = tableau(method)
    drive_key = "motor_tension" if model.variant == "rigid" else "l_drive"
    sched = InputSchedule.parse(inputs, model.topology.n_ropes, drive_key=drive_key)
    table = sched.encode()
    law = fb = fb_state = None
    if sched.feedback is not None:
        law = FeedbackLaw.build(model, sched.feedback, dt)
        fb, fb_state = law.encode(), law.initial_state(model)
    x = check_state(model, example1_state(model) if x0 is None else x0)
    n_ropes = model.topology.n_ropes

    lib = model.library
    u0 = lib.inputs(table, n_ropes, 0.0)
    if law is not None:  # the law at t = 0 (its rate term starts at zero in the loop too)
        u0[:n_ropes] = law.command(x, u0[:n_ropes])
        u0[n_ropes : 2 * n_ropes] = 0.0
    y0 = lib.outputs(x, u0, model.p, model.d)
    check_clear_start(model, y0)
    k = model.y_layout.offsets()["kinetic_energy"][0]
    e0 = float(y0[k] + y0[k + 1] + y0[k + 2])
    energy_limit = energy_limit_factor * max(abs(e0), 1.0)

    times, states, outs = [np.zeros(1)], [x[None, :].copy()], [y0[None, :]]
    drive: list[np.ndarray] = [u0[None, :n_ropes].copy()]
    n_full, rest = divmod(n_steps, decimation)
    plan = []  # (samples, steps per sample, step size)
    per_chunk = max(1, CHUNK_STEPS // decimation)
    left = n_full
    while left > 0:
        plan.append((min(per_chunk, left), decimation, dt))
        left -= plan[-1][0]
    if rest:
        plan.append((1, rest, dt))
    if last_dt:
        plan.append((1, 1, last_dt))
    total_steps = n_steps + (1 if last_dt else 0)

    metadata = {
        "ropearm_version": __version__,
        "model": model.description.to_dict(),
        "topology": model.topology.to_dict(),
        "settings": {
            "t_end_s": t_end,
            "dt_s": dt,
            "method": method,
            "decimation": decimation,
            "energy_limit_factor": energy_limit_factor,
            "inputs": sched.to_dict(),
            "initial_state": x0_list(x),
            "variant": model.variant,
            "formulation": model.formulation,
            **({"newton_rtol": newton_rtol, "newton_atol": newton_atol} if implicit else {}),
        },
        "library_key": model.built.key,
    }
    steps, status, t_stop = 0, LoopStatus.OK, 0.0
    newton = np.zeros(2, dtype=np.int64)
    # CPU time of this thread: the compiled loop runs here; other threads of the process
    # (BLAS threads spinning after a design, a server's event loop) are not the run's cost
    cpu0, wall0 = time.thread_time(), time.perf_counter()
    last_snapshot = wall0
    for samples, decim, h in plan:
        t = steps * dt
        if implicit:
            status, done, t_stop, _, xx, yy = lib.integrate_implicit(
                model.p, model.d, x, t, h, samples, decim, table, n_ropes, newton_rtol,
                newton_atol, 8, energy_limit, newton, fb=fb, fb_state=fb_state, drive=drive,
            )  # fmt: skip
        else:
            status, done, t_stop, _, xx, yy = lib.integrate(
                model.p, model.d, x, t, h, samples, decim, table, n_ropes, tab.arrays(),
                energy_limit, fb=fb, fb_state=fb_state, drive=drive,
            )  # fmt: skip
        # times from the step count, so that chunking never accumulates round-off
        times.append(t_end if h != dt else (steps + decim * np.arange(1, done + 1)) * dt)
        states.append(xx)
        outs.append(yy)
        steps += done * decim
        if progress is not None:
            progress(steps / total_steps, min(steps * dt, t_end))
        if snapshot is not None and time.perf_counter() - last_snapshot >= snapshot_every_s:
            last_snapshot = time.perf_counter()
            snapshot(
                SimulationResult(
                    times=np.concatenate([np.atleast_1d(v) for v in times]),
                    states=np.concatenate(states),
                    outputs=np.concatenate(outs),
                    metadata=dict(metadata, partial=True),
                    steps=steps,
                )
            )
        if status in _FAILED:
            raise RuntimeError(f"simulate: {_STATUS_TEXT[status]}")
        if status != LoopStatus.OK:
            break
    cpu, wall = time.thread_time() - cpu0, time.perf_counter() - wall0

    if implicit:
        metadata["settings"]["newton_iterations"] = int(newton[0])
        metadata["settings"]["jacobian_updates"] = int(newton[1])
    message = ""
    if status != LoopStatus.OK:
        hint = ""
        if status in _DIVERGED and model.variant == "rigid" and sched.feedback is None:
            hint = (
                "; rigid ropes at constant motor tension make the straight arm statically "
                "unstable (negative geometric stiffness of the tensioned ropes, no elastic "
                "rope stiffness to hold it; see docs/rigid_variants.md)"
            )
        elif status in _DIVERGED and not implicit:
            hint = (
                f"; dt = {dt:g} s is probably above the {method} stability bound "
                "beta / (2 pi f_max) (see `ropearm stability`); reduce dt"
            )
        message = f"diverged at t = {t_stop:.6g} s: {_STATUS_TEXT.get(status, status)}{hint}"
        if status != LoopStatus.OK:
            steps = max(steps, math.ceil(t_stop / dt - 1e-9))
    result = SimulationResult(
        times=np.concatenate([np.atleast_1d(v) for v in times]),
        states=np.concatenate(states),
        outputs=np.concatenate(outs),
        metadata=metadata,
        cpu_s=cpu,
        wall_s=wall,
        steps=steps,
        # stopped early: diverged, or the implicit method's Newton iterations failed
        diverged=status != LoopStatus.OK,
        message=message,
        drive_command=np.concatenate(drive),  # recorded by the loop (m or N), saved with it
    )
    return result


#: the penetration (m) below which a start counts as touching, not overlapping (round-off of
#: a start placed exactly on a surface)
START_PENETRATION_TOL_M = 1e-9


def check_clear_start(model: Model, y: np.ndarray) -> None:
    """ModelError naming the obstacle (``environment.obstacles[i]``) that the arm penetrates
    by more than :data:`START_PENETRATION_TOL_M` at the initial state (outputs ``y``), with
    the capsule and the penetration (m)."""
    top = model.topology
    if not top.obstacles:
        return
    clearance = y[model.y_layout.slice("clearance")].reshape(top.n_capsules, top.n_obstacles)
    capsule, obstacle = np.unravel_index(int(np.argmin(clearance)), clearance.shape)
    depth = -float(clearance[capsule, obstacle])
    if depth > START_PENETRATION_TOL_M:
        name = model.description.obstacles[obstacle].name
        body = "the tip" if capsule == top.n_links else f"link {capsule + 1}"
        raise ModelError(
            f"environment.obstacles[{obstacle}]",
            f"obstacle {name!r} overlaps {body} at the initial state (penetration "
            f"{depth:.6g} m); move the obstacle or start the arm clear of it",
        )


def x0_list(x: np.ndarray) -> list[float]:
    return [float(v) for v in x]
