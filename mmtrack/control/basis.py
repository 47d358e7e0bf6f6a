"""Input parametrization over the horizon: ``δU = Φ θ`` with ``p`` basis functions per channel.

``scalar_basis`` returns the ``N × p`` matrix of one channel; every input
channel uses the same functions, so ``Φ = Φ_scalar ⊗ I_m`` with ``δU`` stacked
by stage and ``θ`` stacked by basis function.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline

BASES = ("identity", "linear", "bspline", "laguerre")


def scalar_basis(
    kind: str, N: int, p: int, laguerre_pole: float = 0.8, knot_growth: float = 1.0
) -> np.ndarray:
    """``N × p`` basis of one input channel over an ``N``-stage horizon.

    ``identity``: ``p = N``, one free input per stage (the ordinary LTV-MPC).
    ``linear``: piecewise-linear hat functions on ``p`` knots from stage 0 to
    stage N − 1, consecutive knot spacings growing by ``knot_growth`` (1: evenly
    spread; > 1: dense near the start, where the first inputs are decided); the
    input at a knot is the coefficient, and between knots it is interpolated.
    ``bspline``: clamped cubic B-splines with ``p`` control points (p ≥ 4).
    ``laguerre``: discrete orthonormal Laguerre functions with pole ``a``.
    """
    if kind == "identity":
        if p != N:
            raise ValueError(f"identity basis needs p = N ({N}), got {p}")
        return np.eye(N)
    if not 1 <= p <= N:
        raise ValueError(f"basis size p must be in 1..{N}, got {p}")
    stages = np.arange(N, dtype=float)
    if kind == "linear":
        if p == 1:
            return np.ones((N, 1))
        spacing = knot_growth ** np.arange(p - 1)
        knots = np.concatenate(([0.0], np.cumsum(spacing))) * (N - 1.0) / spacing.sum()
        return np.column_stack([np.interp(stages, knots, np.eye(p)[j]) for j in range(p)])
    if kind == "bspline":
        degree = 3
        if p < degree + 1:
            raise ValueError("bspline basis needs p >= 4")
        inner = np.linspace(0.0, N - 1.0, p - degree + 1)
        t = np.concatenate(([0.0] * degree, inner, [N - 1.0] * degree))
        return BSpline.design_matrix(stages, t, degree).toarray()
    if kind == "laguerre":
        a = laguerre_pole
        if not 0 <= a < 1:
            raise ValueError("laguerre pole must be in [0, 1)")
        beta = 1.0 - a * a
        L = np.zeros((N, p))
        L[:, 0] = np.sqrt(beta) * a**stages
        for j in range(1, p):
            prev = L[:, j - 1]
            col = np.zeros(N)
            col[0] = -a * prev[0]
            for k in range(1, N):
                col[k] = a * col[k - 1] + prev[k - 1] - a * prev[k]
            L[:, j] = col
        return L
    raise ValueError(f"unknown basis '{kind}' (one of {', '.join(BASES)})")


def input_basis(
    kind: str, N: int, p: int, m: int, laguerre_pole: float = 0.8, knot_growth: float = 1.0
) -> np.ndarray:
    """Full ``(N m) × (p m)`` basis ``Φ = Φ_scalar ⊗ I_m``."""
    return np.kron(scalar_basis(kind, N, p, laguerre_pole, knot_growth), np.eye(m))
