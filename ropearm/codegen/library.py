"""ctypes binding of a compiled model library (generated functions and the C time loop).

The signatures and status codes come from the loop's header ``csrc/ropearm_loop.h`` (parsed
by :mod:`.contract`): nothing here repeats them.

Calls release the GIL (ctypes does so for every foreign call), and the C side keeps no global
mutable state, so one :class:`CompiledLibrary` serves many threads at once.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from .contract import JACOBIAN_MACRO, LOOP, STATUS_TEXT, LoopStatus

_D = ctypes.POINTER(ctypes.c_double)
_L = ctypes.POINTER(ctypes.c_long)

#: status code of the C loop -> text (from csrc/ropearm_loop.h, see contract.py)
STATUS = STATUS_TEXT


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_D)


def _f64(a, n: int | None = None, name: str = "array") -> np.ndarray:
    arr = np.ascontiguousarray(a, dtype=np.float64).reshape(-1)
    if n is not None and arr.size != n:
        raise ValueError(f"{name}: expected {n} values, got {arr.size}")
    return arr


class CompiledLibrary:
    """One loaded ``libropearm_model.so``."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        lib = ctypes.CDLL(str(self.path))
        self._lib = lib
        # argtypes and restype of every function from the header (contract.py)
        self.functions = LOOP.bind(lib)  # the names of the header's functions in this library
        self.has_jacobian = LOOP.optional(JACOBIAN_MACRO) <= self.functions
        self.nx, self.nu = lib.ropearm_n_x(), lib.ropearm_n_u()
        self.np, self.nd, self.ny = lib.ropearm_n_p(), lib.ropearm_n_d(), lib.ropearm_n_y()

    def _check(self, status: int, what: str) -> None:
        if status != LoopStatus.OK:
            raise RuntimeError(f"{what}: {STATUS_TEXT.get(status, status)}")

    def derived(self, p: np.ndarray) -> np.ndarray:
        p = _f64(p, self.np, "p")
        d = np.empty(self.nd)
        self._check(self._lib.ropearm_eval_derived(_ptr(p), _ptr(d)), "derived")
        return d

    def ode(self, x, u, p, d) -> np.ndarray:
        x, u = _f64(x, self.nx, "x"), _f64(u, self.nu, "u")
        p, d = _f64(p, self.np, "p"), _f64(d, self.nd, "d")
        out = np.empty(self.nx)
        self._check(
            self._lib.ropearm_eval_ode(_ptr(x), _ptr(u), _ptr(p), _ptr(d), _ptr(out)), "ode"
        )
        return out

    def jvp(self, x, u, p, d, dx) -> np.ndarray:
        """J dx with J = d(xdot)/dx (generated forward-mode derivative)."""
        if not self.has_jacobian:
            raise RuntimeError("jvp: this library was built without the Jacobian")
        x, u = _f64(x, self.nx, "x"), _f64(u, self.nu, "u")
        p, d, dx = _f64(p, self.np, "p"), _f64(d, self.nd, "d"), _f64(dx, self.nx, "dx")
        out = np.empty(self.nx)
        self._check(
            self._lib.ropearm_eval_jvp(_ptr(x), _ptr(u), _ptr(p), _ptr(d), _ptr(dx), _ptr(out)),
            "jvp",
        )
        return out

    def _run(self, fn, n_out: int, n_ropes: int, before: list, after: list, drive: list | None):
        """Call a C loop ``fn(*before, out_t, out_x, out_y, out_drive, &n_done, &t_stop,
        *after)`` and return (status, n_done, t_stop, t, X, Y) trimmed to the samples
        written; the drive commands (n_done x n_ropes) are appended to ``drive`` if given."""
        out_t = np.empty(n_out)
        out_x = np.empty((n_out, self.nx))
        out_y = np.empty((n_out, self.ny))
        out_u = np.empty((n_out, n_ropes)) if drive is not None else None
        n_done = ctypes.c_long(0)
        t_stop = ctypes.c_double(0.0)
        status = fn(*before, _ptr(out_t), _ptr(out_x), _ptr(out_y),
                    _ptr(out_u) if out_u is not None else None, ctypes.byref(n_done),
                    ctypes.byref(t_stop), *after)  # fmt: skip
        k = n_done.value
        if drive is not None:
            drive.append(out_u[:k])
        return status, k, t_stop.value, out_t[:k], out_x[:k], out_y[:k]

    @staticmethod
    def _feedback(fb: np.ndarray | None, fb_state: np.ndarray | None) -> list:
        """The (fb, fb_len, fb_state) arguments: NULL, 0, NULL without a feedback block."""
        if fb is None or fb.size == 0:
            return [None, 0, None]
        if fb_state is None or fb_state.dtype != np.float64 or not fb_state.flags.c_contiguous:
            raise ValueError("fb_state: a contiguous float64 array is required with feedback")
        return [_ptr(fb), fb.size, _ptr(fb_state)]

    def integrate_implicit(
        self,
        p,
        d,
        x,
        t0: float,
        dt: float,
        n_out: int,
        decim: int,
        table: np.ndarray,
        n_ropes: int,
        rtol: float,
        atol: float,
        max_iter: int,
        energy_limit: float,
        stats: np.ndarray,
        fb: np.ndarray | None = None,
        fb_state: np.ndarray | None = None,
        drive: list | None = None,
    ):
        """Implicit midpoint steps in C; like :meth:`integrate`. ``stats`` (int64, 2) gets
        the Newton iterations and Jacobian refreshes added."""
        table = _f64(table)
        fb = None if fb is None else _f64(fb)
        before = [_ptr(p), _ptr(d), _ptr(x), float(t0), float(dt), int(n_out), int(decim),
                  _ptr(table), table.size, n_ropes, *self._feedback(fb, fb_state), float(rtol),
                  float(atol), int(max_iter), float(energy_limit)]  # fmt: skip
        return self._run(
            self._lib.ropearm_integrate_implicit, n_out, n_ropes, before,
            [stats.ctypes.data_as(_L)], drive,
        )  # fmt: skip

    def repeat_ode(self, x, u, p, d, n: int) -> None:
        """Evaluate the right-hand side ``n`` times in C (benchmarks)."""
        x, u = _f64(x, self.nx, "x"), _f64(u, self.nu, "u")
        p, d = _f64(p, self.np, "p"), _f64(d, self.nd, "d")
        out = np.empty(self.nx)
        self._check(
            self._lib.ropearm_repeat_ode(_ptr(x), _ptr(u), _ptr(p), _ptr(d), _ptr(out), int(n)),
            "repeat_ode",
        )

    def outputs(self, x, u, p, d) -> np.ndarray:
        x, u = _f64(x, self.nx, "x"), _f64(u, self.nu, "u")
        p, d = _f64(p, self.np, "p"), _f64(d, self.nd, "d")
        out = np.empty(self.ny)
        self._check(
            self._lib.ropearm_eval_outputs(_ptr(x), _ptr(u), _ptr(p), _ptr(d), _ptr(out)), "outputs"
        )
        return out

    def inputs(self, table: np.ndarray, n_ropes: int, t: float) -> np.ndarray:
        table = _f64(table)
        u = np.empty(self.nu)
        self._check(
            self._lib.ropearm_eval_inputs(_ptr(table), table.size, n_ropes, float(t), _ptr(u)),
            "inputs",
        )
        return u

    def integrate(
        self,
        p,
        d,
        x,
        t0: float,
        dt: float,
        n_out: int,
        decim: int,
        table: np.ndarray,
        n_ropes: int,
        tableau,
        energy_limit: float,
        fb: np.ndarray | None = None,
        fb_state: np.ndarray | None = None,
        drive: list | None = None,
    ):
        """Run ``n_out * decim`` steps in C. Returns (status, n_done, t_stop, t, X, Y); ``x``
        (float64, contiguous) is updated in place to the last state. ``fb``: a feedback block
        (layout: ``csrc/ropearm_loop.h``; None: open loop) with its state ``fb_state``
        (float64, 1 + n_ropes + n_x, zeros at the start of a run, updated in place); the drive
        command of every sample (n_done x n_ropes: m or N) is appended to ``drive`` if given."""
        a, b, c = (_f64(v) for v in tableau)
        table = _f64(table)
        fb = None if fb is None else _f64(fb)
        before = [_ptr(p), _ptr(d), _ptr(x), float(t0), float(dt), int(n_out), int(decim),
                  _ptr(table), table.size, n_ropes, *self._feedback(fb, fb_state), b.size,
                  _ptr(a), _ptr(b), _ptr(c), float(energy_limit)]  # fmt: skip
        return self._run(self._lib.ropearm_integrate, n_out, n_ropes, before, [], drive)
