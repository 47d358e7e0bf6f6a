"""mmtrack: offline trajectory tracking for non-holonomic mobile manipulators.

The public API (:mod:`mmtrack.api`) is loaded on first use, so ``mmtrack --help`` does
not pay for the numerical stack.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.2.0"
__all__ = ["__version__", "load_run", "retime_plan", "run_statistics", "simulate"]

if TYPE_CHECKING:
    from mmtrack.api import load_run, retime_plan, run_statistics, simulate


def __getattr__(name: str) -> Any:
    if name in __all__:
        from mmtrack import api

        return getattr(api, name)
    raise AttributeError(f"module 'mmtrack' has no attribute {name!r}")
