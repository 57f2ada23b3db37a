"""The package's small error hierarchy (STYLE.md §6).

``MjTeleopError`` is the base.  ``SceneError`` is also a ``ValueError``: it is
raised for bad user input and always names the file, the field, the value and
what would be accepted.  ``DivergenceError`` carries the partial trajectory of
a run that was stopped.  ``DependencyNotInstalled`` says how to install what
is missing.
"""

from __future__ import annotations

import errno as _errno
from typing import Any

__all__ = ["ArgumentError", "DependencyNotInstalled", "DivergenceError", "Interrupted",
           "MjTeleopError", "os_error_text", "OutputError", "renamed_parameters",
           "RenderError", "RunFolderError", "SceneError"]

class MjTeleopError(Exception):
    """Base class of every error mj-teleop raises on purpose."""


class SceneError(MjTeleopError, ValueError):
    """Bad user input: a scene file, a ``--set`` override or a flag."""


class ArgumentError(MjTeleopError, TypeError):
    """A public function was given an argument of the wrong kind (a string where a
    ``Scene`` goes, an executor without ``submit``): the message names the function, the
    parameter, what it got and what it accepts."""


class RunFolderError(SceneError):
    """A run folder (trajectory.npz, scene.toml) that is missing, damaged or inconsistent."""


class Interrupted(BaseException):
    """SIGTERM arrived (SIGINT is Python's ``KeyboardInterrupt``); ``signum`` says which.

    A ``BaseException`` like ``KeyboardInterrupt``, so no ``except Exception``
    swallows it on its way to the CLI, which exits 128 + signum.
    """

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"interrupted by signal {signum}")


class OutputError(MjTeleopError):
    """The operating system refused to write an output (a full disk, a read-only or
    unwritable folder, a name too long, a path the kernel refuses): the message names
    the flag, the path, the file and the errno's meaning, and what was left behind.

    Attributes:
      os_error: the ``OSError`` the system raised.
      errno: its errno (``errno.ENOSPC``, ...), or None.
    """

    def __init__(self, message: str, os_error: OSError | None = None):
        self.os_error = os_error
        self.errno = os_error.errno if os_error is not None else None
        super().__init__(message)


class DependencyNotInstalled(MjTeleopError, ImportError):
    """An optional dependency is missing; the message is the install command."""


class RenderError(MjTeleopError):
    """Offscreen rendering could not be set up (no GL backend, buffer too small)."""


class DivergenceError(MjTeleopError):
    """The closed loop blew up: a signal became non-finite or left its bound.

    Attributes:
      time: simulated time (s) of the first bad sample.
      signal: the name of the offending signal.
      value: its value there.
      trajectory: the run up to (excluding) the bad sample, a ``Trajectory``.
    """

    def __init__(self, time: float, signal: str, value: float, trajectory: Any = None):
        self.time = time
        self.signal = signal
        self.value = value
        self.trajectory = trajectory
        super().__init__(
            f"simulation diverged at t = {time:.6g} s: {signal} = {value!r} "
            "(non-finite or beyond its bound); the trajectory up to that point was kept"
        )


def renamed_parameters(mapping: dict[str, str]) -> Any:
    """A context manager that re-raises a ``SceneError`` with the library's parameter
    names (``w_max``) replaced by what the caller knows them as (``--w-max``).

    The library names its own parameters; the command line maps them to its
    flags with this (STYLE.md §12: a thin CLI over one library call).
    """
    import contextlib
    import re

    pattern = re.compile(r"(?<![\w.-])(" + "|".join(map(re.escape, mapping)) + r")(?![\w-])")

    @contextlib.contextmanager
    def scope() -> Any:
        try:
            yield
        except SceneError as exc:
            raise SceneError(pattern.sub(lambda m: mapping[m.group(1)], str(exc))) from None

    return scope()


def os_error_text(exc: OSError) -> str:
    """An ``OSError`` as words: what the errno means and its name, e.g. "No space left on
    device (ENOSPC)", after the file it concerned when that is known."""
    meaning = exc.strerror or str(exc)
    name = _errno.errorcode.get(exc.errno) if exc.errno is not None else None
    text = f"{meaning} ({name})" if name else meaning
    return f"{exc.filename}: {text}" if exc.filename else text
