"""The one integrator of mmtrack: classical fourth-order Runge–Kutta."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, TypeVar


class _Vector(Protocol):
    """What RK4 does with a state: add two, scale by a number."""

    def __add__(self: V, other: V, /) -> V: ...

    def __rmul__(self: V, scale: float, /) -> V: ...


V = TypeVar("V", bound=_Vector)


def rk4(f: Callable[[V], V], x: V, h: Any, k1: V | None = None) -> V:
    """One classical Runge–Kutta step of length ``h`` of ``ẋ = f(x)``: the one integrator of
    mmtrack, for numpy arrays (the plant), CasADi expressions (the NMPC, the generated
    dynamics) and states carrying sensitivities (the linearization) alike. ``k1``: ``f(x)``
    when the caller has it already; ``h`` a number, or a symbol of the expressions' kind."""
    k1 = f(x) if k1 is None else k1
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
