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

A signal never raises outside the command's work.  Under
``handling(marked=True)`` (the command line) it raises only inside ``working()``
blocks: one that lands before the work starts (while
the arguments are read) is remembered and raised as the work starts; one that
lands after the work ended (while the command prints its outcome, returns, or
the interpreter finalises) is *late*.  For the program itself
(``handling(program=True)``: the console script and ``python -m mj_teleop.cli``)
a late signal ends the process at once, quietly: stdout and stderr flushed,
one line on stderr (none if the command already said it was interrupted),
exit 128 + the signal's number, no traceback from wherever the interpreter
was.  For a caller's in-process call the handlers the caller had are put back
and a late signal is sent again to them.

Pure standard library.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

from mj_teleop.errors import Interrupted

__all__ = [
    "consume", "handling", "held", "left", "pending", "raise_if_pending", "working", "wrote"]

_pending: list[int] = []  # the signals received while ``handling`` is active, oldest first
_held: list[int] = []  # the signals received inside ``held`` blocks, not yet raised
_depth = [0]  # how many ``held`` blocks the main thread is in
_late: list[int] = []  # the signals received after the work ended, inside ``handling``
# What a signal does now: None (``handling`` not active), "before" the work (remember),
# "working" (raise), "after" the work (late: remember), "exiting" (the program's
# command has ended: end the process at once).
_mode: list[str | None] = [None]
_written: list[str] = []  # what the command has put in place whole (``wrote``)
_said = [False]  # a signal was raised into the command's work (which says it was interrupted)


def pending() -> int | None:
    """The first signal received and not yet handled by the command, or None."""
    return _pending[0] if _pending else None


def consume() -> int | None:
    """Forget the remembered signals and return the first (None: none): for a command
    that ends its work at a signal and then writes what it did (``mj-teleop serve``)."""
    first = pending()
    _pending.clear()
    return first


def wrote(path: object) -> None:
    """The command has put ``path`` in place whole (``OutputFolder``'s swap): an interrupt
    after it must not say that nothing was written."""
    _written.append(str(path))


def left() -> str:
    """What an interrupted command leaves, for its message: "nothing was written", or
    what it had put in place whole before the signal."""
    if not _written:
        return "nothing was written"
    return f"{', '.join(_written)} had been written whole; nothing else was"


def raise_if_pending() -> None:
    """Raise the remembered signal (``KeyboardInterrupt`` or ``Interrupted``), if any."""
    if _pending:
        _raise(_pending[0])


def _raise(signum: int) -> None:
    _said[0] = True  # the command catches it and says so
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Interrupted(signum)


def _exit_late(signum: int, said: bool, _exit=os._exit, _write=os.write, _sys=sys) -> None:
    """End the process for a signal that came after the program's command had ended:
    what it printed flushed, one line (none if it said it was interrupted), 128 + signum."""
    for stream in (_sys.stdout, _sys.stderr):
        try:
            stream.flush()
        except BaseException:  # closed, a broken pipe, a flush this signal cut into
            pass
    if not said:
        name = "SIGINT" if signum == 2 else f"signal {signum}"
        try:
            _write(2, f"\nmj-teleop: interrupted ({name}) after the command had ended; "
                      "what it wrote stands\n".encode())
        except BaseException:
            pass
    _exit(128 + signum)


def _on_signal(signum: int, frame: object, _mode=_mode, _late=_late, _pending=_pending,
               _depth=_depth, _held=_held, _said=_said, _exit_late=_exit_late) -> None:
    # The state is bound at definition: the handler can run while the interpreter
    # finalises, after it has wiped this module's globals.
    mode = _mode[0]
    if mode == "exiting":
        _exit_late(signum, _said[0])
    if mode == "after":
        _late.append(signum)
        return
    _pending.append(signum)
    if mode == "before":  # raised when the work starts
        return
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
            if _mode[0] in ("working", None):
                _raise(first)


@contextlib.contextmanager
def handling(*, marked: bool = False, program: bool = False) -> Iterator[None]:
    """While the block runs (main thread only), SIGTERM, and SIGINT unless it was
    inherited ignored, raise and are remembered (module docstring).

    ``marked``: the command's work is marked by ``working()`` blocks inside, and only
    there does a signal raise (the command line: not while it reads its arguments or
    prints what ended the work); otherwise the whole block is the work.  ``program``:
    the block is the whole program's command (the console script, ``python -m``):
    from its end until the process exits a signal ends the process at once (128 +
    signum, one line); otherwise the caller's handlers are put back at its end, and a
    signal that came after the work is sent again to them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _pending.clear()
    _late.clear()
    _written.clear()
    _said[0] = False
    _mode[0] = "before" if marked else "working"
    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, _on_signal)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _on_signal)
    try:
        yield
    finally:
        was, _mode[0] = _mode[0], "after"  # from here a signal is late: remembered only
        if was == "before":  # the work never started (a usage error): what came is late
            _late[:0] = _pending
        if program:
            _mode[0] = "exiting"
            if _late:
                _exit_late(_late[0], _said[0])
        else:
            for signum, handler in previous.items():
                signal.signal(signum, handler)
            _mode[0] = None
            again = list(_late)
            _pending.clear()
            _held.clear()
            _late.clear()
            _written.clear()
            for signum in again:  # to the caller's handlers, as if it came a moment later
                signal.raise_signal(signum)


@contextlib.contextmanager
def working() -> Iterator[None]:
    """Inside ``handling``: the command's work, where a signal raises.  One remembered
    before the block (it landed while the arguments were read) is raised as it starts;
    from the block's end a signal is late (``handling``)."""
    if threading.current_thread() is not threading.main_thread() or _mode[0] is None:
        yield
        return
    _mode[0] = "working"
    try:
        raise_if_pending()
        yield
    finally:
        _mode[0] = "after"

