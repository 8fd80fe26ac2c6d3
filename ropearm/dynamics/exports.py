"""What the unrolled and the looped expression graph share: the set of functions the C
library exports, and the expansion formulation's saddle-point solve."""

from __future__ import annotations

import casadi as ca
import numpy as np

ARG_NAMES = ["x", "u", "p", "d"]


def saddle_point_accelerations(mass, bias, g: np.ndarray, gamma) -> ca.MX:
    """The accelerations of ``M a = b + G^T lambda``, ``G a = gamma`` (MX): ``M`` solved
    once for ``b`` and ``G^T`` by CasADi's generated LDL factorisation, then the Schur
    complement ``G M^-1 G^T lambda = gamma - G M^-1 b``."""
    g = ca.DM(g)
    sol = ca.solve(mass, ca.horzcat(bias, g.T), "ldl")
    free, resp = sol[:, 0], sol[:, 1:]
    lam = ca.solve(ca.mtimes(g, resp), gamma - ca.mtimes(g, free), "ldl")
    return free + ca.mtimes(resp, lam)


def exported_functions(
    graph, derived: ca.Function, ode: ca.Function, jvp_of_ode: bool = False
) -> dict[str, ca.Function]:
    """``ropearm_derived(p) -> d``, ``ropearm_ode(x, u, p, d) -> xdot``,
    ``ropearm_outputs(x, u, p, d) -> y`` and, when the topology asks for the Jacobian,
    ``ropearm_ode_jvp(x, u, p, d, dx) -> J dx`` (forward-mode AD) of ``graph`` (a
    ``SymbolicModel`` or a ``LoopedModel``): of its ``xdot`` expression, or with
    ``jvp_of_ode`` of the ``ode`` function itself (MX, through its branches)."""
    args = [graph.x, graph.u, graph.p, graph.d]
    out = {
        "derived": derived,
        "ode": ode,
        "outputs": ca.Function("ropearm_outputs", args, [graph.y], ARG_NAMES, ["y"]),
    }
    if graph.top.jacobian and jvp_of_ode:
        mx = [ca.MX.sym(n, ode.sparsity_in(i)) for i, n in enumerate(ARG_NAMES)]
        dx = ca.MX.sym("dx", graph.x.numel())
        out["ode_jvp"] = ca.Function(
            "ropearm_ode_jvp",
            [*mx, dx],
            [ca.jtimes(ode(*mx), mx[0], dx)],
            [*ARG_NAMES, "dx"],
            ["jdx"],
        )
    elif graph.top.jacobian:
        dx = type(graph.x).sym("dx", graph.x.numel())
        out["ode_jvp"] = ca.Function(
            "ropearm_ode_jvp",
            [*args, dx],
            [ca.jtimes(graph.xdot, graph.x, dx)],
            [*ARG_NAMES, "dx"],
            ["jdx"],
        )
    return out


def analysis_functions_mx(graph) -> dict[str, ca.Function]:
    """``ropearm_<name>(x, u, p)`` of an MX graph (looped, or unrolled with obstacles) for
    every :data:`~.interface.ANALYSIS` expression, the derived parameters computed inside by
    the graph's ``derived`` function (one evaluation of the graph for all of them)."""
    exprs = {
        "outputs": graph.y,
        "joint_forces": graph.joint_forces,
        "rope_wrenches": graph.rope_wrenches,
        "kinetic_energy": graph.kinetic_energy,
        "potential_energy": graph.potential_energy,
        "xdot": graph.xdot,
        "qdd": graph.qdd,
    }
    inner = ca.Function("inner", [graph.x, graph.u, graph.p, graph.d], list(exprs.values()))
    x, u, p = (ca.MX.sym(n, s.shape) for n, s in zip("xup", (graph.x, graph.u, graph.p),
                                                     strict=True))  # fmt: skip
    values = inner(x, u, p, graph.derived(p))
    return {
        k: ca.Function(f"ropearm_{k}", [x, u, p], [v], ["x", "u", "p"], [k])
        for k, v in zip(exprs, values, strict=True)
    }
