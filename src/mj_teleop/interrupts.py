"""SIGINT and SIGTERM that always stop the command: raised, and remembered.

The command line (``cli.main``) installs ``handling()``: a signal raises
``KeyboardInterrupt`` (SIGINT) or ``errors.Interrupted`` (SIGTERM) in the main
thread, as Python does, and is also *remembered*.  An exception raised inside
a ``__del__``, a weakref or garbage-collector callback is printed and dropped
by the interpreter ("Exception ignored in ..."); the memory is what makes such
a swallowed signal still stop the command: ``raise_if_pending()`` raises it
again, and it is called where work goes on (every progress update, every
chunk of a run, each point of a sweep) and, last, by ``OutputFolder`` just
before it would replace a folder, so an interrupted command never leaves a
finished-looking folder.  A process that inherits SIGINT ignored (a
background job of a non-interactive shell) keeps it ignored.

Pure standard library.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

from mj_teleop.errors import Interrupted

__all__ = ["consume", "handling", "held", "pending", "raise_if_pending"]

_pending: list[int] = []  # the signals received while ``handling`` is active, oldest first
_held: list[int] = []  # the signals received inside ``held`` blocks, not yet raised
_depth = [0]  # how many ``held`` blocks the main thread is in


def pending() -> int | None:
    """The first signal received and not yet handled by the command, or None."""
    return _pending[0] if _pending else None


def consume() -> int | None:
    """Forget the remembered signals and return the first (None: none): for a command
    that ends its work at a signal and then writes what it did (``mj-teleop serve``)."""
    first = pending()
    _pending.clear()
    return first


def raise_if_pending() -> None:
    """Raise the remembered signal (``KeyboardInterrupt`` or ``Interrupted``), if any."""
    if _pending:
        _raise(_pending[0])


def _raise(signum: int) -> None:
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Interrupted(signum)


def _on_signal(signum: int, frame: object) -> None:
    _pending.append(signum)
    if _depth[0] > 0:  # inside ``held``: raised when the block ends
        _held.append(signum)
        return
    _raise(signum)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """While ``handling`` is active, a SIGINT or SIGTERM that comes inside the block is
    raised when the block ends, not inside it: for a few statements that must not be cut
    in two (a pool starting a worker and recording it).  The handler runs in the main
    thread whichever thread the kernel gave the signal to, so this holds where blocking
    the main thread's signal mask would not (a library's own threads take the signal).
    Outside ``handling`` (Python's own SIGINT handler), and off the main thread,
    nothing is held."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _depth[0] += 1
    try:
        yield
    finally:
        _depth[0] -= 1
        if _depth[0] == 0 and _held:
            first = _held[0]
            _held.clear()
            _raise(first)


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """While the block runs (main thread only): SIGTERM, and SIGINT unless it was
    inherited ignored, raise and are remembered (module docstring)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _pending.clear()
    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, _on_signal)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _on_signal)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _pending.clear()
        _held.clear()
