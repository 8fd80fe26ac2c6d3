"""Derived parameters: parameter-only sub-expressions hoisted out of the time loop.

CasADi cannot tell that an expression depends on the parameters alone, so the graph builders
hand such expressions (spatial inertias, rest lengths, spring stiffnesses, ...) to
:class:`DerivedParameters`, which replaces each by a symbol of the vector ``d``. The generated
function ``ropearm_derived(p) -> d`` evaluates them once per parameter set.
"""

from __future__ import annotations

import casadi as ca

SX = ca.SX


class DerivedParameters:
    def __init__(self) -> None:
        self.symbols: list[SX] = []
        self.expressions: list[SX] = []

    def __call__(self, expr) -> SX:
        """``expr`` (a function of p only) with every non-constant entry replaced by a symbol."""
        expr = SX(expr)
        out = SX.zeros(expr.shape)
        for i in range(expr.numel()):
            e = expr[i]
            if e.is_constant():
                out[i] = e
            else:
                sym = SX.sym(f"d{len(self.symbols)}")
                self.symbols.append(sym)
                self.expressions.append(e)
                out[i] = sym
        return out

    @property
    def d(self) -> SX:
        return ca.vertcat(*self.symbols)

    @property
    def d_expr(self) -> SX:
        return ca.vertcat(*self.expressions)
