"""Dense QPs as plain objects, and the solvers that take them.

``minimize ½ zᵀ H z + fᵀ z  subject to  lb ≤ A z ≤ ub,  z_lb ≤ z ≤ z_ub``

Solvers: ``daqp`` (dual active set, its own binding; the default, chosen by
``benchmarks/bench_qp.py``), ``qpoases`` through CasADi's conic interface,
``osqp`` and ``proxqp`` through their bindings. (CasADi's ``qrqp`` was tried and
dropped: on our QPs it hit its iteration limit in 2 of 5 random cases.) Infinite
bounds are replaced by ±1e20 for qpOASES and ProxQP, which mishandle them. Every
failure is reported through :class:`QPResult` (``ok = False``), never raised:
the controller decides how to fall back. Solver banners are kept off stdout.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from mmtrack.errors import ConfigError
from mmtrack.interrupts import reraise_pending

SOLVERS = ("daqp", "qpoases", "osqp", "proxqp")


@dataclass(frozen=True)
class QP:
    """A dense convex QP (``H`` symmetric positive definite)."""

    H: np.ndarray
    f: np.ndarray
    A: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    z_lb: np.ndarray
    z_ub: np.ndarray

    @property
    def n(self) -> int:
        return int(self.f.size)


@dataclass(frozen=True)
class QPResult:
    z: np.ndarray
    ok: bool
    status: str
    iterations: int
    seconds: float


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Redirect the process's file descriptor 1 to /dev/null (C libraries print there)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def _daqp() -> Callable[[QP], tuple[np.ndarray, bool, str, int]]:
    import daqp

    def solve(qp: QP) -> tuple[np.ndarray, bool, str, int]:
        n = qp.n
        upper = np.concatenate((qp.z_ub, qp.ub))
        lower = np.concatenate((qp.z_lb, qp.lb))
        sense = np.zeros(upper.size, dtype=np.int32)
        z, _, flag, info = daqp.solve(
            np.ascontiguousarray(qp.H),
            qp.f.copy(),
            np.ascontiguousarray(qp.A),
            upper,
            lower,
            sense,
        )
        # flags 1 (optimal) and 2 (soft optimal) are solutions
        return np.asarray(z)[:n], flag in (1, 2), f"daqp:{flag}", int(info.get("iterations", 0))

    return solve


def _casadi(plugin: str) -> Callable[[QP], tuple[np.ndarray, bool, str, int]]:
    import casadi as ca

    cache: dict[tuple[int, int], object] = {}

    def solve(qp: QP) -> tuple[np.ndarray, bool, str, int]:
        key = (qp.n, qp.A.shape[0])
        if key not in cache:
            options: dict[str, Any] = {"error_on_fail": False, "printLevel": "none"}
            sparsity = {
                "h": ca.DM.ones(qp.n, qp.n).sparsity(),
                "a": ca.DM.ones(*qp.A.shape).sparsity(),
            }
            with quiet_stdout():
                cache[key] = ca.conic("qp", plugin, sparsity, options)
        solver = cache[key]
        with quiet_stdout():
            sol = solver(h=qp.H, g=qp.f, a=qp.A, lba=qp.lb, uba=qp.ub, lbx=qp.z_lb, ubx=qp.z_ub)  # type: ignore[operator]
        stats = solver.stats()  # type: ignore[attr-defined]
        ok = bool(stats.get("success", False))
        if not ok:
            del cache[key]  # a failed qpOASES instance can poison the next solves: rebuild it
        return (
            np.asarray(sol["x"]).ravel(),
            ok,
            f"{plugin}:{stats.get('return_status', '')}",
            int(stats.get("iter_count", 0) or 0),
        )

    return solve


def _osqp() -> Callable[[QP], tuple[np.ndarray, bool, str, int]]:
    import osqp
    from scipy import sparse

    def solve(qp: QP) -> tuple[np.ndarray, bool, str, int]:
        A = sparse.csc_matrix(np.vstack((np.eye(qp.n), qp.A)))
        solver = osqp.OSQP()
        solver.setup(
            sparse.csc_matrix(np.triu(qp.H)),
            qp.f,
            A,
            np.concatenate((qp.z_lb, qp.lb)),
            np.concatenate((qp.z_ub, qp.ub)),
            verbose=False,
            eps_abs=1e-6,
            eps_rel=1e-6,
            polishing=True,
            max_iter=20_000,
        )
        res = solver.solve(raise_error=False)  # a failed solve is a status, read below
        status = str(res.info.status)
        return np.asarray(res.x), "solved" in status.lower(), f"osqp:{status}", int(res.info.iter)

    return solve


def _proxqp() -> Callable[[QP], tuple[np.ndarray, bool, str, int]]:
    import proxsuite

    def solve(qp: QP) -> tuple[np.ndarray, bool, str, int]:
        A = np.vstack((np.eye(qp.n), qp.A))
        res = proxsuite.proxqp.dense.solve(
            H=qp.H,
            g=qp.f,
            C=A,
            l=np.concatenate((qp.z_lb, qp.lb)),
            u=np.concatenate((qp.z_ub, qp.ub)),
            eps_abs=1e-8,
            max_iter=10_000,
        )
        status = str(res.info.status)
        return np.asarray(res.x), status.endswith("SOLVED"), f"proxqp:{status}", int(res.info.iter)

    return solve


def _finite(qp: QP, big: float = 1e20) -> QP:
    def clip(b: np.ndarray) -> np.ndarray:
        return np.clip(b, -big, big)

    return QP(qp.H, qp.f, qp.A, clip(qp.lb), clip(qp.ub), clip(qp.z_lb), clip(qp.z_ub))


class QPSolver:
    """A named QP solver with timing and failure capture.

    Raises
    ------
    ConfigError
        If the solver name is unknown or its package is not installed.
    """

    def __init__(self, name: str) -> None:
        factories = {
            "daqp": _daqp,
            "osqp": _osqp,
            "proxqp": _proxqp,
            "qpoases": lambda: _casadi("qpoases"),
        }
        if name not in factories:
            raise ConfigError(f"unknown QP solver '{name}' (one of {', '.join(SOLVERS)})")
        try:
            self._solve = factories[name]()
        except ImportError as exc:
            raise ConfigError(f"QP solver '{name}' is not installed ({exc})") from exc
        self.name = name

    def solve(self, qp: QP) -> QPResult:
        start = time.perf_counter()
        if self.name in ("qpoases", "proxqp"):
            qp = _finite(qp)
        try:
            z, ok, status, iterations = self._solve(qp)
        except Exception as exc:  # a solver crash is a failed solve, reported, not fatal
            reraise_pending()
            z, ok, status, iterations = np.zeros(qp.n), False, f"{self.name}:exception {exc}", 0
        ok = ok and bool(np.all(np.isfinite(z)))
        return QPResult(z, ok, status, iterations, time.perf_counter() - start)
