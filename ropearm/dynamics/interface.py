"""What every expression graph of a topology provides: :class:`SymbolicDynamics`.

Three classes build the dynamics of a :class:`~ropearm.dynamics.topology.Topology` as a
CasADi graph, picked by :func:`ropearm.dynamics.graphs.expression_graph`:
:class:`~ropearm.dynamics.symbolic.SymbolicModel` (``unrolled``: one SX expression, every
link written out), :class:`~ropearm.dynamics.contact_graph.ContactGraph` (``unrolled`` with
obstacles: that arm with its contacts as kernel calls, MX) and
:class:`~ropearm.dynamics.looped.model.LoopedModel` (``looped``: MX over SX kernels called in
loops, obstacles included). They declare this protocol (they subclass it), and the code
generation (:func:`ropearm.codegen.build.generate_sources`), the analyses
(:func:`ropearm.compiled.analysis_graph`: vibration analysis, linearization, the FMU's
dependencies) and the planner use nothing else of them.

For one topology they expose the same functions (:meth:`functions`,
:meth:`analysis_functions`) with the same input and output names and sizes, except the size
of the derived parameters ``d``, whose packing is each graph's own (only
``ropearm_derived`` makes it, and only the same graph's functions read it).

Expressions are SX (unrolled) or MX (looped, or with obstacles) in the graph's symbols
``x``, ``u``, ``p`` and ``d``; :meth:`with_derived` turns one into an expression of
``(x, u, p)``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import casadi as ca

from .layout import Layout
from .topology import Topology

#: the functions the generated C library exports (``ode_jvp`` only with ``Topology.jacobian``)
EXPORTED = ("derived", "ode", "outputs", "ode_jvp")
#: the functions of :meth:`SymbolicDynamics.analysis_functions`, all of ``(x, u, p)``
ANALYSIS = (
    "outputs",
    "joint_forces",
    "rope_wrenches",
    "kinetic_energy",
    "potential_energy",
    "xdot",
    "qdd",
)


@runtime_checkable
class SymbolicDynamics(Protocol):
    """The expression graph of one topology (and variant, formulation).

    Attributes (expressions in ``x``, ``u``, ``p``, ``d`` unless said otherwise):

    * ``top``: the topology; ``x_layout``, ``u_layout``, ``p_layout``, ``y_layout``: the
      layouts of the state, input, parameter and output vectors
      (:mod:`ropearm.dynamics.layout`);
    * ``x``, ``u``, ``p``, ``d``: the symbols (state, input, parameters, derived parameters);
    * ``xdot``: dx/dt, ``qdd``: dv/dt (None in the unrolled graph of the ``expansion``
      formulation, whose saddle-point solve lives in the MX function ``functions()["ode"]``;
      :meth:`analysis_functions` has both for every formulation);
    * ``kinematic_rates``: dq/dt (platform origin velocity in the world, quaternion rate,
      joint or group rates);
    * ``y``: the output vector (:func:`~ropearm.dynamics.layout.output_layout`);
    * ``kinetic_energy``, ``potential_energy`` (J; connecting and driving ropes),
      ``linear_momentum`` (world, kg*m/s), ``angular_momentum`` (world, about the centre of
      mass, kg*m^2/s), ``com`` (world, m);
    * ``joint_forces``: the connecting ropes' joint torques (N*m); ``rope_wrenches``: the
      driving ropes' wrench on every body (force, moment; body frame).
    """

    top: Topology
    x_layout: Layout
    u_layout: Layout
    p_layout: Layout
    y_layout: Layout
    x: Any
    u: Any
    p: Any
    d: Any
    xdot: Any
    qdd: Any
    kinematic_rates: Any
    y: Any
    kinetic_energy: Any
    potential_energy: Any
    linear_momentum: Any
    angular_momentum: Any
    com: Any
    joint_forces: Any
    rope_wrenches: Any

    def functions(self) -> dict[str, ca.Function]:
        """The functions the generated C library exports, by short name (:data:`EXPORTED`):
        ``ropearm_derived(p) -> d``, ``ropearm_ode(x, u, p, d) -> xdot``,
        ``ropearm_outputs(x, u, p, d) -> y`` and with ``top.jacobian``
        ``ropearm_ode_jvp(x, u, p, d, dx) -> jdx`` (the Jacobian of xdot times dx)."""
        ...

    def analysis_functions(self) -> dict[str, ca.Function]:
        """Functions of ``(x, u, p)`` (the derived parameters computed inside) for the
        analyses and tests, by name (:data:`ANALYSIS`): ``ropearm_<name>`` with the
        output ``<name>``."""
        ...

    def mass_matrix(self) -> Any:
        """M(q) in full coordinates (platform linear, angular, joints): exact, O(N^2)."""
        ...

    def full_residual(self, acc: Any) -> Any:
        """``M(q) a - b(x, u)`` in full coordinates for the full-coordinate accelerations
        ``acc`` (platform linear m/s^2 and angular rad/s^2, platform frame; joints rad/s^2),
        every applied force in ``b`` (constraint forces excluded); O(N)."""
        ...

    def inverse_dynamics_residual(self, acc: Any) -> Any:
        """``M(q) a - b(x, u)`` in the formulation's velocity coordinates (group coordinates
        when ``reduced``) for the accelerations ``acc`` in them; zero at ``acc = qdd`` (the
        expansion formulation's constraint forces are not in it); O(N)."""
        ...

    def with_derived(self, expr: Any) -> Any:
        """``expr`` with the derived parameters computed from ``p``: of ``(x, u, p)`` only."""
        ...


def function_signature(f: ca.Function) -> tuple:
    """``(name, inputs, outputs)`` of ``f``, each input and output as (name, shape)."""
    return (
        f.name(),
        tuple((f.name_in(i), f.size_in(i)) for i in range(f.n_in())),
        tuple((f.name_out(i), f.size_out(i)) for i in range(f.n_out())),
    )


__all__ = ["ANALYSIS", "EXPORTED", "SymbolicDynamics", "function_signature"]
