"""The immutable run-time model: a description, its topology, parameters and compiled code.

Like MuJoCo's ``mjModel`` and Pinocchio's ``Model``, a :class:`Model` never changes after it
is made and holds no simulation state, so one instance serves any number of simulations and
threads. Changing a number of the description gives a new :class:`Model` that reuses the same
compiled library (see :meth:`Model.with_description`).
"""

from __future__ import annotations

import functools
import threading
from pathlib import Path

import numpy as np

from .codegen.build import BuiltLibrary, Progress, build_library
from .codegen.library import CompiledLibrary
from .dynamics.layout import (
    BAUMGARTE_RATE,
    Layout,
    input_layout,
    output_layout,
    pack_parameters,
    parameter_layout,
    state_layout,
)
from .dynamics.topology import Topology
from .model.description import ModelDescription
from .model.presets import preset

_LOCK = threading.Lock()
_LIBRARIES: dict[Path, CompiledLibrary] = {}


def _load(built: BuiltLibrary) -> CompiledLibrary:
    with _LOCK:
        lib = _LIBRARIES.get(built.path)
        if lib is None:
            lib = CompiledLibrary(built.path)
            _LIBRARIES[built.path] = lib
        return lib


@functools.lru_cache(maxsize=8)
def symbolic_model(top: Topology):
    """The unrolled expression graph of a topology (built once per process): SX, or with
    obstacles the unrolled arm with its contacts as kernel calls
    (:func:`~ropearm.dynamics.graphs.expression_graph`)."""
    from .dynamics.graphs import expression_graph

    return expression_graph(top.with_codegen("unrolled") if top.codegen != "unrolled" else top)


@functools.lru_cache(maxsize=8)
def analysis_graph(top: Topology):
    """The expression graph the analyses differentiate (built once per process): the one
    that generates the topology's code (:func:`~ropearm.dynamics.graphs.expression_graph`:
    looped, MX over loop kernels, for a looped topology, which builds in a fraction of a
    second at any size; else unrolled). Each offers ``x``, ``u``, ``p``, ``xdot``, ``y``,
    ``kinematic_rates``, ``mass_matrix()``, ``full_residual(a)`` and ``with_derived(expr)``."""
    from .dynamics.graphs import expression_graph

    if top.codegen == "looped":
        return expression_graph(top)
    return symbolic_model(top)


class Model:
    """A compiled manipulator model (immutable)."""

    __slots__ = (
        "built",
        "d",
        "description",
        "library",
        "p",
        "p_layout",
        "topology",
        "u_layout",
        "x_layout",
        "y_layout",
    )

    def __init__(
        self,
        description: ModelDescription,
        *,
        variant: str = "elastic",
        formulation: str | None = None,
        capstan: bool | None = None,
        jacobian: bool = False,
        codegen: str | None = None,
        baumgarte_rate: float = BAUMGARTE_RATE,
        progress: Progress | None = None,
        _built: BuiltLibrary | None = None,
    ) -> None:
        """Compile (or load from the cache) ``description`` as ``variant`` (``elastic``,
        ``rigid-connecting`` or ``rigid``) in ``formulation`` (``reduced`` or ``expansion``
        for the rigid variants). ``baumgarte_rate`` (rad/s) sets the constraint
        stabilisation of the expansion formulation (alpha = 2 r, beta = r^2); ``jacobian``
        compiles the state Jacobian too (implicit integration, statics); ``codegen`` chooses
        ``unrolled`` or ``looped`` generated code (default: by size, see
        :func:`~ropearm.dynamics.topology.automatic_codegen`)."""
        if not isinstance(description, ModelDescription):
            raise TypeError(
                "description: must be a ModelDescription (use Model.from_preset "
                "or ModelDescription.from_dict)"
            )
        top = Topology.of(
            description,
            capstan=capstan,
            variant=variant,
            formulation=formulation,
            jacobian=jacobian,
            codegen=codegen,
        )
        built = _built if _built is not None else build_library(top, progress)
        lib = _load(built)
        p = pack_parameters(description, top, baumgarte_rate=baumgarte_rate)
        p.setflags(write=False)
        d = lib.derived(p)
        d.setflags(write=False)
        for name, value in (
            ("description", description),
            ("topology", top),
            ("built", built),
            ("library", lib),
            ("p", p),
            ("d", d),
            ("x_layout", state_layout(top)),
            ("u_layout", input_layout(top)),
            ("p_layout", parameter_layout(top)),
            ("y_layout", output_layout(top)),
        ):
            object.__setattr__(self, name, value)

    def __setattr__(self, name, value):
        raise AttributeError("Model is immutable; make a new one with with_description()")

    @classmethod
    def from_preset(cls, name: str, **kwargs) -> Model:
        return cls(preset(name), **kwargs)

    def replace(
        self,
        description: ModelDescription | None = None,
        *,
        variant: str | None = None,
        formulation: str | None = None,
        jacobian: bool | None = None,
        codegen: str | None = None,
    ) -> Model:
        """A model with another description, variant, Jacobian option or code generation
        mode; reuses this compiled library when the resulting topology is the same. An arm
        of the same structure keeps this model's ``codegen``; another one gets the
        automatic choice unless ``codegen`` is given."""
        t = self.topology
        desc = description if description is not None else self.description
        variant = variant or t.variant
        if formulation is None and variant == t.variant:
            formulation = t.formulation
        top = Topology.of(
            desc,
            capstan=t.capstan or None,
            variant=variant,
            formulation=formulation,
            jacobian=t.jacobian if jacobian is None else jacobian,
            codegen=codegen,
        )
        if codegen is None and (top.group_sizes, top.rope_bodies) == (t.group_sizes, t.rope_bodies):
            top = top.with_codegen(t.codegen)  # same structure: keep this model's choice
        return Model(
            desc,
            variant=top.variant,
            formulation=top.formulation,
            capstan=top.capstan,
            jacobian=top.jacobian,
            codegen=top.codegen,
            baumgarte_rate=self.baumgarte_rate,
            _built=self.built if top == t else None,
        )

    def with_description(self, description: ModelDescription) -> Model:
        """A model with other numbers; reuses this compiled library when the topology matches."""
        return self.replace(description)

    def with_variant(self, variant: str, formulation: str | None = None) -> Model:
        """The same description as another variant (its own compiled library)."""
        return self.replace(variant=variant, formulation=formulation)

    def with_jacobian(self) -> Model:
        """This model with the generated state Jacobian (implicit integration, statics)."""
        return self if self.topology.jacobian else self.replace(jacobian=True)

    @property
    def variant(self) -> str:
        return self.topology.variant

    @property
    def formulation(self) -> str:
        return self.topology.formulation

    @property
    def baumgarte_rate(self) -> float:
        return float(np.sqrt(self.p[self.p_layout.slice("stabilization.beta")][0]))

    # ------------------------------------------------------------------ conveniences
    @property
    def name(self) -> str:
        return self.description.name

    @property
    def nx(self) -> int:
        return self.topology.nx

    @property
    def nu(self) -> int:
        return self.u_layout.size

    def symbolic(self):
        """The unrolled CasADi SX expression graph of the topology (built on first use; the
        analyses use :func:`analysis_graph`, the looped one for looped models)."""
        return symbolic_model(self.topology)

    def zero_input(self) -> np.ndarray:
        return np.zeros(self.nu)

    def ode(self, x, u=None) -> np.ndarray:
        """State derivative (compiled), ``u`` defaults to zero input."""
        return self.library.ode(x, self.zero_input() if u is None else u, self.p, self.d)

    def outputs(self, x, u=None) -> dict[str, np.ndarray]:
        """Diagnostic outputs by name (compiled), shaped per :func:`output_layout`."""
        y = self.library.outputs(x, self.zero_input() if u is None else u, self.p, self.d)
        return unpack_shaped(self.y_layout, y)

    def __repr__(self) -> str:
        top = self.topology
        return (
            f"Model({self.name!r}, {top.variant}/{top.formulation}, links={top.n_links}, "
            f"groups={top.n_groups}, ropes={top.n_ropes}, capstan={top.capstan}, "
            f"library={self.built.key})"
        )


def unpack_shaped(layout: Layout, vec: np.ndarray) -> dict[str, np.ndarray]:
    """Blocks of ``vec`` (last axis) by name, reshaped to their layout shape."""
    vec = np.asarray(vec)
    lead = vec.shape[:-1]
    out = {}
    for name, (k, shape) in layout.offsets().items():
        n = int(np.prod(shape))
        block = vec[..., k : k + n]
        out[name] = block.reshape(*lead, *shape) if shape not in ((1,),) else block[..., 0]
    return out
