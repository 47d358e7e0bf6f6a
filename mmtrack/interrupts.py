"""Ctrl-C and SIGTERM while a foreign library runs.

CasADi (IPOPT, FATROP, HPIPM, its code generation) polls Python's signal handlers during a
long call; the exception a handler raises there (``KeyboardInterrupt``, :class:`Terminated`)
comes back out of the call as a ``RuntimeError``, which a solver wrapper would take for a
failed solve and carry on from (a run outlived its SIGTERM by a minute). The handlers
installed here remember the signal, and every wrapper of a foreign call re-raises it
before reading an error as the library's own (:func:`reraise_pending`).

Some calls do not poll at all and take seconds (building an IPOPT solver, ~30 s for the
converged NMPC; a solve, ~2 s): Python runs its handlers in the main thread only, between
bytecodes, so the signal would wait for them. :func:`responsive` runs such a call in a
worker thread (CasADi releases the GIL) while the main thread waits, ready for the signal,
and acts on one a foreign call before took in and returned from normally (CasADi's
symbolic operations do: the SIGTERM then waited for the next 30 s solver build).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable
from types import FrameType
from typing import NoReturn, TypeVar

T = TypeVar("T")
POLL = 0.05  # s, how often the waiting main thread lets a signal in


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C, so no temp or half-written file stays."""


_pending: list[type[BaseException]] = []


def _on_signal(signum: int, frame: FrameType | None) -> None:
    kind: type[BaseException] = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
    _pending.append(kind)
    raise kind


def install() -> None:
    """Handle SIGINT (``KeyboardInterrupt``, exit 130) and SIGTERM (:class:`Terminated`,
    exit 143), remembering each; only from the main thread (where Python runs handlers)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _on_signal)
        signal.signal(signal.SIGTERM, _on_signal)


def reraise_pending() -> None:
    """Raise the interrupt that arrived during a foreign call, if one did (call it first
    in every ``except`` that catches a foreign library's ``RuntimeError``)."""
    if _pending:
        raise _pending[-1]


def responsive(call: Callable[[], T]) -> T:
    """``call()`` (a long foreign call that releases the GIL) in a worker thread while the
    main thread waits for it, so Ctrl-C and SIGTERM take effect within :data:`POLL` s: the
    main thread then unwinds (its cleanup runs) and the worker is left to the process's
    exit. Off the main thread (no signals there) ``call()`` runs in place."""
    if threading.current_thread() is not threading.main_thread():
        return call()
    outcome: dict[str, object] = {}

    def run() -> None:
        try:
            outcome["value"] = call()
        except BaseException as exc:  # re-raised in the caller's thread
            outcome["error"] = exc

    reraise_pending()  # one a foreign call before this one swallowed (CasADi's symbolics)
    worker = threading.Thread(target=run, name="mmtrack-foreign-call", daemon=True)
    worker.start()
    while worker.is_alive():  # only a signal ends the wait early: the call goes on in C
        worker.join(POLL)
        reraise_pending()
    if "error" in outcome:
        raise outcome["error"]  # type: ignore[misc]
    return outcome["value"]  # type: ignore[return-value]


def leave(code: int | str | None) -> NoReturn:
    """Exit with ``code``; after an interrupt (the cleanup done while unwinding) without
    the interpreter's finalization, the standard streams flushed first: a foreign call
    still running in its worker, or CasADi's state cut off in the middle of building a
    solver, crashes the finalization (a segmentation fault instead of exit 130)."""
    status = code if isinstance(code, int) else (0 if code is None else 1)
    if _pending:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(status)
    sys.exit(code)
