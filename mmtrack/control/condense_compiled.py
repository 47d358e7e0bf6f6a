"""The condensing of :mod:`mmtrack.control.condense` as one compiled call: ``condense.c``
(the prediction and the cost in ``θ``) built with the system C compiler once per machine
(:func:`mmtrack.model.compiled.build.compile_library`), loaded through ctypes.

Chosen with the dynamics by ``MMTRACK_BACKEND``: ``auto`` and ``compiled`` use the kernel
(``auto`` falls back to numpy after a one-line notice when it cannot be built, ``compiled``
fails), ``casadi`` and ``pinocchio`` use numpy. Both give the same QPs to rounding
(``tests/test_condense_compiled.py``).
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable
from importlib import resources

import numpy as np

from mmtrack.control.condense import Condensed, LTVProblem, Prediction, cost, predict
from mmtrack.errors import ConfigError
from mmtrack.model import compiled
from mmtrack.model.compiled.build import BuildError, compile_library
from mmtrack.model.compiled.library import contiguous

Condenser = Callable[[LTVProblem], Condensed]
FLAGS = ("-O3", "-march=native", "-shared", "-fPIC")


def numpy_condense(prob: LTVProblem) -> Condensed:
    """``prob`` condensed in numpy (the fallback)."""
    prediction = predict(prob)
    return Condensed(prediction, *cost(prob, prediction))


class CompiledCondenser:
    """``condense.c``'s ``mm_condense`` from the shared library at ``path``."""

    def __init__(self, path: str) -> None:
        self.path = path
        library = ctypes.CDLL(path)
        self._kernel = library.mm_condense
        self._kernel.argtypes = [ctypes.c_int] * 4 + [ctypes.c_void_p] * 18
        self._kernel.restype = ctypes.c_int
        self._work_size = library.mm_condense_work
        self._work_size.argtypes = [ctypes.c_int] * 4
        self._work_size.restype = ctypes.c_long
        self._work: dict[tuple[int, ...], np.ndarray] = {}  # by problem shape

    def __call__(self, prob: LTVProblem) -> Condensed:
        """``prob`` condensed by the kernel; by numpy when ``prob`` lacks the structure the
        kernel needs (a ``Q`` without Cholesky factor, a ``Φ`` without its Kronecker form)."""
        U, S, scalar, T = prob.Q_factor, prob.input_map, prob.scalar, prob.input_cost
        if U is None or S is None or scalar is None or T is None:
            return numpy_condense(prob)
        N, nx, nu = prob.B.shape
        p = scalar.shape[1]
        nt = p * nu
        Psi, psi = np.empty((N, nx, nt)), np.empty((N, nx))
        H, f = np.empty((nt, nt)), np.empty(nt)
        arrays = (prob.A, prob.B, prob.r, prob.dx0, U, prob.w, prob.R_rate, prob.Phi, S, T, scalar)
        inputs = [contiguous(a) for a in (*arrays, prob.du_prev)]
        target = None if prob.x_target is None else contiguous(prob.x_target)
        pointers: list[int | None] = [a.ctypes.data for a in inputs]
        pointers += [None if target is None else target.ctypes.data]
        shape = (N, nx, nu, nt)
        if shape not in self._work:
            self._work[shape] = np.empty(self._work_size(*shape))
        pointers += [a.ctypes.data for a in (Psi, psi, H, f, self._work[shape])]
        status = self._kernel(N, nx, nu, p, *pointers)
        if status != 0:
            raise RuntimeError(f"compiled condensing returned {status}")
        return Condensed(Prediction(Psi, psi), H, f)


def condenser() -> Condenser:
    """The condensing the backend chosen by ``MMTRACK_BACKEND`` asks for."""
    choice = compiled.backend()
    if choice in ("casadi", "pinocchio"):
        return numpy_condense
    try:
        return _load()
    except BuildError as exc:
        if choice == "compiled":
            raise ConfigError(f"MMTRACK_BACKEND=compiled, but {exc}") from exc
        compiled.fallback_notice(exc)
        return numpy_condense


@functools.cache
def _load() -> CompiledCondenser:
    try:
        source = resources.files("mmtrack.control").joinpath("condense.c").read_bytes()
    except OSError as exc:
        raise BuildError(f"the condensing kernel is missing from the installation: {exc}") from exc
    path = compile_library("condense", {"condense.c": source}, FLAGS)
    try:
        return CompiledCondenser(str(path))
    except OSError as exc:
        raise BuildError(f"cannot load {path}: {exc}") from exc
