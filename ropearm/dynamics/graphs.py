"""The expression graph of a topology: :func:`expression_graph`, the one place that picks it.

* ``looped`` codegen: :class:`~ropearm.dynamics.looped.model.LoopedModel` (MX over SX
  kernels called in loops), obstacles included;
* ``unrolled`` without obstacles: :class:`~ropearm.dynamics.symbolic.SymbolicModel` (one SX
  expression; exactly the code an arm alone has always had);
* ``unrolled`` with obstacles: :class:`~ropearm.dynamics.contact_graph.ContactGraph` (the
  unrolled arm, its contacts as kernel calls).
"""

from __future__ import annotations

from .interface import SymbolicDynamics
from .topology import Topology


def expression_graph(top: Topology) -> SymbolicDynamics:
    """The expression graph that generates the code of ``top`` (and that the analyses
    differentiate)."""
    if top.codegen == "looped":
        from .looped.model import LoopedModel

        return LoopedModel(top)
    if top.obstacles:
        from .contact_graph import ContactGraph

        return ContactGraph(top)
    from .symbolic import SymbolicModel

    return SymbolicModel(top)


__all__ = ["expression_graph"]
