"""Time-step stability of explicit Runge-Kutta methods (paper Sec. 4.1).

For the test equation ``x' = lambda x`` one step multiplies by the stability function
``E(z) = 1 + z b^T (I - z A)^-1 1``, a polynomial of degree s for an explicit method with
coefficients ``b^T A^(k-1) 1``. An undamped mode of frequency f has ``lambda = +-2 pi f i``,
so the step must keep ``z = 2 pi f h i`` inside the stability interval on the imaginary axis
``[0, i beta]``: ``h_max = beta / (2 pi f_max)``. beta is computed here from the tableau as
the first positive root of ``|E(iy)|^2 - 1`` (RK4: 2 sqrt 2; RK3: sqrt 3; explicit Euler and
RK2: none, beta = 0: they amplify every undamped mode).

The measured bound bisects the step of real simulations of Numerical Example 1 between
stable and diverged. A run is called diverged when it stops being finite, or when its total
energy departs from the initial value by more than ``DIVERGENCE_ENERGY_REL`` (1e-2) over the
horizon: a stable run at these steps stays below 1e-5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

from .compiled import Model
from .enums import EXPLICIT_METHODS
from .sim.tableaux import ButcherTableau, tableau

DIVERGENCE_ENERGY_REL = 1e-2


def stability_polynomial(tab: ButcherTableau) -> np.ndarray:
    """Coefficients c_0..c_s (ascending powers of z) of E(z) for an explicit method."""
    a, b = np.asarray(tab.a, dtype=float), np.asarray(tab.b, dtype=float)
    coeffs = [1.0]
    v = np.ones(b.size)
    for _ in range(b.size):
        coeffs.append(float(b @ v))
        v = a @ v
    return np.array(coeffs)


def amplification(tab: ButcherTableau, z: np.ndarray) -> np.ndarray:
    """|E(z)| at complex points z."""
    return np.abs(P.polyval(np.asarray(z, dtype=complex), stability_polynomial(tab)))


def imaginary_axis_bound(tab: ButcherTableau) -> float:
    """beta: the largest y with |E(i t)| <= 1 for all t in [0, y] (0 if there is none)."""
    c = stability_polynomial(tab)
    # E(iy) = re(y) + i im(y); |E|^2 - 1 as a real polynomial in y
    powers = np.array([1j**k for k in range(c.size)])
    re, im = np.real(c * powers), np.imag(c * powers)
    g = P.polysub(P.polyadd(P.polymul(re, re), P.polymul(im, im)), [1.0])
    g = np.where(np.abs(g) < 1e-14 * np.max(np.abs(g)), 0.0, g)
    nz = np.nonzero(g)[0]
    if nz.size == 0:
        return math.inf
    if g[nz[0]] > 0:  # grows right away: no interval
        return 0.0
    roots = P.polyroots(g)
    real = sorted(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 1e-9)
    return float(real[0]) if real else math.inf


@dataclass
class StabilityResult:
    method: str
    beta_imag: float
    f_max_hz: float
    predicted_dt_max_s: float
    measured_dt_max_s: float | None = None
    bisection: list | None = None
    extra: dict | None = None

    def summary(self) -> dict:
        out = {
            "method": self.method,
            "beta_imag": self.beta_imag,
            "f_max_hz": self.f_max_hz,
            "predicted_dt_max_s": self.predicted_dt_max_s,
            "measured_dt_max_s": self.measured_dt_max_s,
            "divergence_criterion": (
                "non-finite state or |E(t) - E(0)| / |E(0)| > "
                f"{DIVERGENCE_ENERGY_REL:g} over the horizon"
            ),
        }
        if self.measured_dt_max_s is not None and self.predicted_dt_max_s > 0:
            out["measured_over_predicted"] = self.measured_dt_max_s / self.predicted_dt_max_s
        if self.bisection is not None:
            out["bisection"] = self.bisection
            out["bisection_runs"] = len(self.bisection)
        out.update(self.extra or {})
        return out


def predicted_step_bound(tab: ButcherTableau, f_max_hz: float) -> float:
    return imaginary_axis_bound(tab) / (2.0 * math.pi * f_max_hz)


def is_stable(model: Model, dt: float, method: str, t_end: float, x0=None) -> bool:
    from .sim.simulate import simulate

    n = max(1, round(t_end / dt))
    res = simulate(
        model,
        x0,
        t_end=n * dt,
        dt=dt,
        method=method,
        decimation=max(1, n // 200),
        energy_limit_factor=1e6,
    )
    if res.diverged:
        return False
    e = res.total_energy
    return bool(
        np.all(np.isfinite(e)) and np.max(np.abs(e - e[0])) <= DIVERGENCE_ENERGY_REL * abs(e[0])
    )


class NoStepBound(ValueError):
    """The bisection found no bound where the vibration analysis puts it: unstable at every
    step down to ``guess / span`` (a rest state that is itself unstable, for example buckled
    by the rope pretension), or stable at every step up to ``guess * span``."""


def measured_step_bound(
    model: Model,
    method: str = "rk4",
    *,
    guess: float,
    t_end: float = 1.0,
    rel_tol: float = 1e-3,
    x0=None,
    span: float = 64.0,
    max_steps: int | None = None,
) -> tuple[float, list]:
    """The largest stable step (s) by bisection on simulations of Numerical Example 1 (or
    ``x0``), searched within ``[guess / span, guess * span]`` (:class:`NoStepBound`
    outside it); also the log of the probes (``dt_s``, ``stable``). A probe of more than
    ``max_steps`` steps is refused (ModelError naming ``t_end``)."""
    from .model.errors import ModelError

    lo, hi = 0.5 * guess, 2.0 * guess
    log: list[dict] = []

    def stable(dt: float) -> bool:
        if max_steps is not None and t_end / dt > max_steps:
            raise ModelError(
                "t_end",
                f"a bisection run of {t_end:g} s at dt = {dt:.3g} s takes "
                f"{t_end / dt:.3g} steps, over the limit of {max_steps} steps per run",
            )
        ok = is_stable(model, dt, method, t_end, x0)
        log.append({"dt_s": dt, "stable": ok})
        return ok

    while not stable(lo):
        hi, lo = lo, 0.5 * lo
        if lo < guess / span:
            raise NoStepBound(
                f"no stable {method} step down to {hi:.3g} s ({span:g} x below the predicted "
                f"bound {guess:.3g} s): the rest state is unstable (for example buckled by "
                "the rope pretension)"
            )
    while stable(hi):
        lo, hi = hi, 2.0 * hi
        if hi > guess * span:
            raise NoStepBound(
                f"every {method} step up to {lo:.3g} s ({span:g} x the predicted bound) is "
                "stable: the bound is not where the vibration analysis puts it"
            )
    while hi - lo > rel_tol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo, log


def stability_analysis(
    model: Model,
    method: str = "rk4",
    *,
    measure: bool = False,
    variant: str = "elastic",
    t_end: float = 1.0,
    rel_tol: float = 1e-3,
    max_steps: int | None = None,
) -> StabilityResult:
    """Predicted (and optionally measured) largest stable step of ``method`` for ``model``.

    The measured bound bisects on runs of ``t_end`` seconds to ``rel_tol`` (relative); it
    raises :class:`NoStepBound` when no bound lies within 64 x of the prediction; a run of
    more than ``max_steps`` steps is refused."""
    from .modal import modal_analysis

    tab = tableau(method)
    modal = modal_analysis(model, variant=variant)
    f_max = modal.f_max_hz
    beta = imaginary_axis_bound(tab)
    pred = beta / (2.0 * math.pi * f_max)
    res = StabilityResult(method, float(beta), f_max, pred)
    if modal.reduced is not None:
        # the paper's figure is (M_v, K_dv) in full coordinates; the exactly constrained
        # system (reduced to group coordinates) allows a far larger step
        f_red = modal.reduced.f_max_hz
        res.extra = {
            "variant": variant,
            "reduced_f_max_hz": f_red,
            "reduced_predicted_dt_max_s": beta / (2.0 * math.pi * f_red),
        }
    if measure:
        if variant != "elastic":
            raise ValueError("measure: the measured bound simulates the elastic model only")
        if beta == 0.0:
            raise ValueError(
                f"measure: {method} has no stability interval on the imaginary "
                "axis, every step amplifies the undamped modes"
            )
        res.measured_dt_max_s, res.bisection = measured_step_bound(
            model, method, guess=pred, t_end=t_end, rel_tol=rel_tol, max_steps=max_steps
        )
    return res


#: the automatic step is this fraction of the predicted stability bound
AUTO_STEP_SAFETY = 0.9

#: the effective mass of a contact at a link's capsule, as a fraction of the body's mass:
#: a free slender rod pushed sideways at its end (m / 4), the lightest a chain link can be
CONTACT_MASS_FRACTION = 0.25


def contact_frequency_hz(description) -> float:
    """The highest contact frequency (Hz) of a description's obstacles, 0 without any:
    ``sqrt(k_c / m_c) / (2 pi)`` with ``k_c`` the contact's linearised stiffness at its
    ``reference_force_n`` (:meth:`~ropearm.model.environment.ContactParameters.
    linearised_stiffness_n_per_m`) and ``m_c`` :data:`CONTACT_MASS_FRACTION` of the lightest
    capsule's body (a link; the last one with the tip's mass)."""
    if not description.obstacles:
        return 0.0
    masses = [lk.mass_kg for lk in description.links]
    masses[-1] += description.tip.mass_kg
    m_c = CONTACT_MASS_FRACTION * min(masses)
    k_c = max(o.contact.linearised_stiffness_n_per_m() for o in description.obstacles)
    return math.sqrt(k_c / m_c) / (2.0 * math.pi)


def auto_step(model: Model, method: str = "rk4", *, grid_s: float | None = None) -> float:
    """The automatic fixed step (s) of ``model``: the one rule behind ``dt = "auto"`` in
    every front end (CLI, service, sweeps) and the FMU's default internal step.

    It is ``AUTO_STEP_SAFETY`` (0.9) times the predicted stability bound
    ``beta / (2 pi f_max)`` of ``method`` (an explicit tableau; the implicit method takes
    the RK4 bound, where it is accurate) for the model's variant: the elastic spectrum for
    ``elastic``; the exactly constrained rigid-connecting spectrum (reduced to group
    coordinates) for ``rigid-connecting`` and for ``rigid`` (which has no rope stiffness
    left: the bound is then conservative). With obstacles, the step also resolves the
    stiffest contact: ``f_max`` is at least :func:`contact_frequency_hz`. With ``grid_s``,
    the largest ``grid_s / n`` (n = 1, 2, ...) at or below it, so that the steps land on a
    grid of ``grid_s`` seconds.
    """
    tab_name = method if method in EXPLICIT_METHODS else "rk4"
    elastic = model if model.variant == "elastic" else model.with_variant("elastic")
    if model.variant == "elastic":
        res = stability_analysis(elastic, tab_name)
        bound = res.predicted_dt_max_s
    else:
        res = stability_analysis(elastic, tab_name, variant="rigid-connecting")
        bound = res.extra["reduced_predicted_dt_max_s"]
    f_contact = contact_frequency_hz(model.description)
    if f_contact > 0.0:
        bound = min(bound, res.beta_imag / (2.0 * math.pi * f_contact))
    if not (bound > 0.0 and math.isfinite(bound)):
        raise ValueError(
            f"dt: {method} has no stability interval on the imaginary axis, so there is no "
            "automatic step; give dt in seconds"
        )
    step = AUTO_STEP_SAFETY * bound
    if grid_s is not None:
        n = max(1, math.ceil(grid_s / step - 1e-12))
        step = grid_s / n
    return step
