"""A real signal to a real ``mj-teleop`` process, at a moment of the test's choosing.

Sending a signal "while it renders" by watching for a file and sleeping is a race
the test can lose: on a loaded machine the command may be further on (or done)
when the signal lands.  Here the command itself stops at the moment named
(``HOLD``), says it is there (a file), and waits for the signal; the test sends it
from outside, so it lands there every time, through the kernel and the
interpreter's own handler as a user's Ctrl-C would.

A moment (``hold``):

``"module:name"`` / ``"module:Class.method"``
    before that function's ``nth`` call (a name bound in that module is replaced,
    so ``"mj_teleop.simulate_jointed:raise_if_pending"`` is that module's own copy);
``"after:module:name"``
    just after that call returned (``"after:mj_teleop.runfolder:OutputFolder._swap"``:
    the folder is in place);
``"import:module"``
    as the command first imports that module;
``"returned"``
    after ``main()`` returned, before the process exits;
``"atexit"``
    inside an atexit callback (the interpreter is shutting down);
``"teardown"``
    inside a ``__del__`` run while the interpreter wipes its modules (where CI's
    SIGINT once landed and printed "Exception ignored in: <module ...>").

The wait is on the signal's wakeup fd, which the interpreter's C handler writes
whatever the Python handler then does (raise, remember, or end the process).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

PRELUDE = r'''
import os, select, signal, sys, time
hold, ready, nth = sys.argv[1], sys.argv[2], int(sys.argv[3])
del sys.argv[1:4]

def _wait(_os=os, _select=select.select, _signal=signal, _ready=ready):
    r, w = _os.pipe()
    _os.set_blocking(w, False)
    old = _signal.set_wakeup_fd(w)
    try:
        with open(_ready, "w"):
            pass
        _select([r], [], [], 120.0)  # the handler runs here (it may raise, or exit)
    finally:
        _signal.set_wakeup_fd(old)
        _os.close(r)
        _os.close(w)

def _wrap(real, when):
    calls = [0]
    def wrapper(*args, **kwargs):
        calls[0] += 1
        if when == "before" and calls[0] == nth:
            _wait()
        out = real(*args, **kwargs)
        if when == "after" and calls[0] == nth:
            _wait()
        return out
    return wrapper

if hold.startswith("import:"):
    import importlib.abc
    name = hold[len("import:"):]

    class _Finder(importlib.abc.MetaPathFinder):
        def find_spec(self, fullname, path, target=None):
            if fullname == name:
                sys.meta_path.remove(self)
                _wait()
            return None

    sys.meta_path.insert(0, _Finder())
elif hold == "atexit":
    import atexit
    atexit.register(_wait)
elif hold == "teardown":
    import types

    class _Held:
        def __del__(self, _wait=_wait):
            _wait()

    _mod = types.ModuleType("zz_held_at_teardown")
    _mod.held = _Held()
    sys.modules[_mod.__name__] = _mod
    del _mod
elif hold != "returned":
    import importlib
    when = "after" if hold.startswith("after:") else "before"
    target = hold[6:] if when == "after" else hold
    module, _, qual = target.partition(":")
    owner = importlib.import_module(module)
    *path, attr = qual.split(".")
    for part in path:
        owner = getattr(owner, part)
    setattr(owner, attr, _wrap(getattr(owner, attr), when))

from mj_teleop.cli import main
code = main()
if hold == "returned":
    _wait()
sys.exit(code)
'''


def _as_from_a_terminal() -> None:
    """In the child: SIGINT at its default, as a shell starts a foreground command (a
    background job of a non-interactive shell inherits it ignored, and Python keeps it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def signal_at(hold: str, argv: list, cwd: Path, sig: int, nth: int = 1,
              timeout: float = 180.0) -> tuple[int, str, str]:
    """Run ``mj-teleop *argv`` in ``cwd``, send ``sig`` once it is held at ``hold``;
    return its exit code, stdout and stderr.  Fails if it ends without reaching it."""
    ready = cwd.parent / f".{cwd.name}.ready-{os.getpid()}-{time.monotonic_ns()}"
    env = dict(os.environ, MUJOCO_GL="egl")
    proc = subprocess.Popen(
        [sys.executable, "-c", PRELUDE, hold, str(ready), str(nth), *map(str, argv)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=cwd,
        preexec_fn=_as_from_a_terminal)
    try:
        t0 = time.monotonic()
        while not ready.exists():
            if proc.poll() is not None:
                out, err = proc.communicate()
                raise AssertionError(f"ended (exit {proc.returncode}) before {hold}: {err}")
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"never reached {hold} in {timeout} s")
            time.sleep(0.02)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        ready.unlink(missing_ok=True)
    return proc.returncode, out, err
