"""The compiled library's loops (``driver.c``) called through ctypes, on numpy arrays."""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

_double = ctypes.c_double
_int = ctypes.c_int
_ptr = ctypes.c_void_p


def _pointer(array: np.ndarray) -> int:
    return int(array.ctypes.data)


def contiguous(values: np.ndarray) -> np.ndarray:
    """``values`` as a C-contiguous float64 array (itself when it already is)."""
    return np.ascontiguousarray(values, dtype=float)


class CompiledDynamics:
    """The generated C of :mod:`~mmtrack.model.compiled.functions` and the loops of
    ``driver.c``: a plant period or a horizon of linearizations in one call. ``p``: the
    plant's parameters (:func:`~mmtrack.model.compiled.functions.parameters`)."""

    def __init__(self, path: str, nx: int, nu: int) -> None:
        self.path, self.nx, self.nu = path, nx, nu
        lib = ctypes.CDLL(path)
        self._derivative = lib.mm_derivative
        self._derivative.argtypes = [_ptr] * 4
        self._advance = lib.mm_advance
        self._advance.argtypes = [_int, _int, _double, *[_ptr] * 6]
        self._jacobians = lib.mm_jacobians
        self._jacobians.argtypes = [_double, *[_ptr] * 6]
        self._along = lib.mm_linearize_along
        self._along.argtypes = [_int, _int, _int, _double, *[_ptr] * 8]
        for function in (self._derivative, self._advance, self._jacobians, self._along):
            function.restype = _int

    @staticmethod
    def _call(function: Any, name: str, *args: np.ndarray | int | float) -> None:
        """Call ``function`` with every array passed as a pointer to its data."""
        pointers = [_pointer(a) if isinstance(a, np.ndarray) else a for a in args]
        status = function(*pointers)
        if status != 0:
            raise RuntimeError(f"compiled {name} returned {status}")

    def derivative(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``ẋ = f(x, u)``."""
        xdot = np.empty(self.nx)
        self._call(self._derivative, "f", contiguous(x), contiguous(u), contiguous(p), xdot)
        return xdot

    def advance(
        self, x: np.ndarray, u: np.ndarray, p: np.ndarray, h: float, steps: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``steps`` RK4 steps of length ``h`` [s] under ``u`` held: the final state, and the
        state at the start of every step and its rate there, (steps, nx) each."""
        x_end, states, rates = (
            np.empty(self.nx),
            np.empty((steps, self.nx)),
            np.empty((steps, self.nx)),
        )
        args = (contiguous(x), contiguous(u), contiguous(p), x_end, states, rates)
        self._call(self._advance, "advance", self.nx, steps, h, *args)
        return x_end, states, rates

    def jacobians(
        self, x: np.ndarray, u: np.ndarray, p: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step and its exact Jacobians ``(x⁺, A, B)``."""
        x_next, A, B = np.empty(self.nx), np.empty((self.nx, self.nx)), np.empty((self.nx, self.nu))
        self._call(
            self._jacobians,
            "jacobians",
            h,
            contiguous(x),
            contiguous(u),
            contiguous(p),
            x_next,
            A,
            B,
        )
        return x_next, A, B

    def linearize_along(
        self, X: np.ndarray, U: np.ndarray, dx0: np.ndarray, dU: np.ndarray, p: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, r)`` about the rollout from ``X[0] + dx0`` under ``U + dU``
        (:func:`mmtrack.control.linearize.linearize_along`)."""
        N, nx, nu = len(U), self.nx, self.nu
        A, B, r = np.empty((N, nx, nx)), np.empty((N, nx, nu)), np.empty((N, nx))
        inputs = (contiguous(X), contiguous(U), contiguous(dx0), contiguous(dU), contiguous(p))
        self._call(self._along, "linearize_along", nx, nu, N, h, *inputs, A, B, r)
        return A, B, r
