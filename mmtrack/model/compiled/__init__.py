"""The plant's dynamics as generated C: the fast path of the plant and the linearization.

The plant's period (its RK4 substeps) and the linearization of its RK4 step are
evaluated by one of three backends, chosen by ``MMTRACK_BACKEND``:

- ``compiled``: the functions of :mod:`~mmtrack.model.compiled.functions` generated as C
  and compiled with the system compiler, once per machine and kinematic structure
  (:mod:`~mmtrack.model.compiled.build`), the loops in C (``driver.c``);
- ``casadi``: the same functions in CasADi's virtual machine, loops in Python
  (:mod:`~mmtrack.model.compiled.virtual`): no compiler needed, the same numbers (bit for
  bit, tested), 10-20× slower;
- ``pinocchio``: pinocchio's CRBA, RNEA and analytic RNEA derivatives
  (:mod:`mmtrack.sim.plant`, :mod:`mmtrack.control.linearize`): the independent
  implementation the other two are tested against (agreeing to ~1e-12 a step; over a
  closed loop the solvers' conditioning makes that ~1e-9).

``auto`` (the default) is ``compiled`` when the library can be built, else ``casadi``
after a one-line notice on stderr; ``compiled`` alone fails with a
:class:`~mmtrack.errors.ConfigError` instead. The controller's condensing
(:mod:`mmtrack.control.condense_compiled`) follows the same choice: compiled C with
``auto`` and ``compiled``, numpy otherwise or when it cannot be built.
"""

from __future__ import annotations

import functools
import os
import sys
from typing import Protocol

import numpy as np
import pinocchio as pin

from mmtrack.errors import ConfigError
from mmtrack.model.compiled.build import BuildError, build_library
from mmtrack.model.compiled.functions import library_functions, parameters
from mmtrack.model.compiled.library import CompiledDynamics
from mmtrack.model.compiled.virtual import VirtualDynamics
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout

__all__ = [
    "BACKENDS",
    "Dynamics",
    "backend",
    "fallback_notice",
    "load",
    "notice",
    "parameters",
    "structure_key",
]

BACKENDS = ("auto", "compiled", "casadi", "pinocchio")


class Dynamics(Protocol):
    """What the plant and the linearization ask of a backend (``p``: the plant's
    parameters, :func:`~mmtrack.model.compiled.functions.parameters`)."""

    nx: int
    nu: int

    def derivative(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray: ...

    def advance(
        self, x: np.ndarray, u: np.ndarray, p: np.ndarray, h: float, steps: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def jacobians(
        self, x: np.ndarray, u: np.ndarray, p: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def linearize_along(
        self, X: np.ndarray, U: np.ndarray, dx0: np.ndarray, dU: np.ndarray, p: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


def backend() -> str:
    """``MMTRACK_BACKEND`` (``auto`` when unset)."""
    value = os.environ.get("MMTRACK_BACKEND", "auto").strip().lower() or "auto"
    if value not in BACKENDS:
        raise ConfigError(f"MMTRACK_BACKEND must be one of {', '.join(BACKENDS)}, not {value!r}")
    return value


def load(robot: RobotModel) -> Dynamics | None:
    """The dynamics backend of ``robot``'s structure; None for ``pinocchio`` (the plant's
    own methods)."""
    choice = backend()
    if choice == "pinocchio":
        return None
    key = (choice, structure_key(robot.model))
    if key in _LOADED:
        return _LOADED[key]
    dynamics: Dynamics
    if choice == "casadi":
        dynamics = VirtualDynamics(robot)
    else:
        try:
            dynamics = _build(robot)
        except BuildError as exc:
            if choice == "compiled":
                raise ConfigError(f"MMTRACK_BACKEND=compiled, but {exc}") from exc
            fallback_notice(exc)
            dynamics = VirtualDynamics(robot)
    _LOADED[key] = dynamics
    return dynamics


_LOADED: dict[tuple[str, str], Dynamics] = {}


def structure_key(model: pin.Model) -> str:
    """What the generated equations depend on: the tree, joint types, axes and placements,
    and gravity (not the inertias: they are parameters)."""
    parts: list[object] = [list(model.parents), model.gravity.linear.tolist()]
    for j in range(model.njoints):
        joint, placement = model.joints[j], model.jointPlacements[j]
        axis = joint.axis.tolist() if joint.shortname() == "JointModelRevoluteUnaligned" else None
        parts += [joint.shortname(), axis, placement.homogeneous.tolist()]
    return repr(parts)


def _build(robot: RobotModel) -> CompiledDynamics:
    L = StateLayout(robot.n_arm)
    path = build_library(library_functions(robot))
    try:
        return CompiledDynamics(str(path), L.nx, L.nu)
    except OSError as exc:
        raise BuildError(f"cannot load {path}: {exc}") from exc


FALLBACK = "using CasADi's virtual machine and numpy condensing (same results, slower)"


def fallback_notice(exc: BuildError) -> None:
    """Say once per process and cause that the pure-Python path is taken."""
    notice(f"mmtrack: {exc}; {FALLBACK}")


@functools.cache
def notice(message: str) -> None:
    """Print ``message`` on stderr once per process."""
    print(message, file=sys.stderr)
