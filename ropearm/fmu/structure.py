"""The FMU's ``ModelStructure``: which knowns every output depends on, from the structural
sparsity of the generated functions (CasADi), never written by hand.

The outputs are ``y = outputs(x, u, p, derived(p))`` evaluated by the core (``ra_fmu.c``)
at the current state with the inputs as set, so

* during stepping (``Outputs``): an output depends on the inputs ``u`` whose column of
  ``dy/du`` is structurally non-zero (direct feedthrough; states are internal to a
  co-simulation FMU);
* at initialization (``InitialUnknowns``): on those inputs and on the parameters: the
  initial-state entries ``x0`` (the core normalises the quaternion, so one quaternion entry
  brings all four) and the model parameters ``p`` (through the derived parameters too).

Every dependency is ``dependent`` (the outputs are nonlinear in their knowns).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..compiled import Model, analysis_graph
from .variables import K_INPUT, K_P, K_P_RANGE, K_STATE, K_X0, K_Y, K_Y_QUAT, K_Y_SUM, Variable

QUATERNION = slice(3, 7)  # state entries of the platform quaternion (w, x, y, z)


@dataclass(frozen=True)
class Dependencies:
    """Value references of the knowns of every output value reference: ``outputs`` while
    stepping (inputs only), ``initial`` at initialization (inputs and parameters)."""

    outputs: dict[int, list[int]]
    initial: dict[int, list[int]]


def _pattern(expr: ca.SX, wrt: ca.SX) -> np.ndarray:
    """Boolean structural Jacobian pattern of ``expr`` with respect to ``wrt``."""
    sp = ca.jacobian_sparsity(expr, wrt)
    out = np.zeros((sp.size1(), sp.size2()), dtype=bool)
    rows, cols = sp.get_triplet()
    out[np.asarray(rows, dtype=int), np.asarray(cols, dtype=int)] = True
    return out


def _output_rows(v: Variable, nx: int) -> tuple[list[int], list[int]]:
    """(rows of y, entries of x) that output variable ``v`` reads."""
    if v.kind == K_STATE:
        return [], [v.index]
    if v.kind == K_Y:
        return [v.index], []
    if v.kind == K_Y_SUM:
        return [v.index, v.index2], []
    if v.kind == K_Y_QUAT:
        return list(range(v.index, v.index + 9)), []
    raise ValueError(f"{v.name}: not an output kind ({v.kind})")


def _known_columns(v: Variable) -> tuple[str, list[int]]:
    """(space, entries) that a known variable ``v`` sets: ``u``, ``x`` (x0) or ``p``."""
    if v.kind == K_INPUT:
        return "u", [v.index]
    if v.kind == K_X0:
        return "x", [v.index]
    if v.kind == K_P:
        return "p", [v.index]
    if v.kind == K_P_RANGE:
        return "p", list(range(v.index, v.index + v.index2))
    return "", []  # internal step, method: no output reads them


def dependencies(model: Model, vars_: list[Variable]) -> Dependencies:
    """The dependencies of every output of the FMU of ``model`` with variables ``vars_``."""
    sm = analysis_graph(model.topology)
    y = sm.with_derived(sm.y)  # y(x, u, p)
    dy = {"x": _pattern(y, sm.x), "u": _pattern(y, sm.u), "p": _pattern(y, sm.p)}
    nx = model.nx
    # the core zeroes the drive rate inputs of the rigid variant before the outputs
    if model.variant == "rigid":
        n = model.topology.n_ropes
        dy["u"][:, n : 2 * n] = False
    knowns = [(v.vr, *_known_columns(v)) for v in vars_ if v.causality in ("input", "parameter")]
    outputs: dict[int, list[int]] = {}
    initial: dict[int, list[int]] = {}
    for v in vars_:
        if v.causality != "output":
            continue
        rows, states = _output_rows(v, nx)
        reads = {
            "u": dy["u"][rows].any(axis=0) if rows else np.zeros(model.nu, dtype=bool),
            "p": dy["p"][rows].any(axis=0) if rows else np.zeros(model.p.size, dtype=bool),
            "x": dy["x"][rows].any(axis=0) if rows else np.zeros(nx, dtype=bool),
        }
        reads["x"][states] = True
        if reads["x"][QUATERNION].any():
            reads["x"][QUATERNION] = True
        hit = [(vr, space) for vr, space, cols in knowns if space and reads[space][cols].any()]
        outputs[v.vr] = [vr for vr, space in hit if space == "u"]
        initial[v.vr] = [vr for vr, _ in hit]
    return Dependencies(outputs, initial)


__all__ = ["Dependencies", "dependencies"]
