"""Static equilibrium by Newton's method on the generated functions.

At rest the accelerations vanish exactly when the generalized forces do (M is non-singular
and the velocity terms are zero), so the equilibrium solves ``a(theta) = 0`` for the joint
(or group) angles theta; the Jacobian comes from the generated Jacobian-vector product. The
platform pose is irrelevant (the ropes act inside the system) and stays where it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .compiled import Model


@dataclass
class Equilibrium:
    state: np.ndarray
    residual: float  # largest acceleration left (rad/s^2 or m/s^2)
    iterations: int
    converged: bool
    group_bending_rad: np.ndarray


def equilibrium(
    model: Model, u: np.ndarray, x_guess: np.ndarray, *, tol: float = 1e-10, max_iter: int = 50
) -> Equilibrium:
    """The rest state nearest ``x_guess`` where every acceleration is zero under input ``u``."""
    model = model.with_jacobian()
    lib = model.library
    top = model.topology
    nq, n = top.nq, top.n_coordinates
    x = np.array(x_guess, dtype=float)
    x[nq:] = 0.0
    cols = np.arange(7, nq)
    acc_rows = np.arange(nq, model.nx)
    res = np.inf
    iterations = 0
    for iterations in range(1, max_iter + 1):  # noqa: B007 (reported below)
        acc = lib.ode(x, u, model.p, model.d)[acc_rows]
        res = float(np.max(np.abs(acc)))
        jac = np.empty((acc_rows.size, n))
        for k, c in enumerate(cols):
            e = np.zeros(model.nx)
            e[c] = 1.0
            jac[:, k] = lib.jvp(x, u, model.p, model.d, e)[acc_rows]
        step = np.linalg.lstsq(jac, -acc, rcond=None)[0]
        # damped: halve the step until the residual decreases
        lam = 1.0
        while lam > 1e-6:
            trial = x.copy()
            trial[cols] += lam * step
            if np.max(np.abs(lib.ode(trial, u, model.p, model.d)[acc_rows])) < res or lam < 1e-3:
                break
            lam *= 0.5
        x = trial
        if np.max(np.abs(lam * step)) < tol:
            acc = lib.ode(x, u, model.p, model.d)[acc_rows]
            res = float(np.max(np.abs(acc)))
            break
    ga = model.outputs(x, u)["group_bending"]
    return Equilibrium(x, res, iterations, bool(np.max(np.abs(lam * step)) < tol), ga)
