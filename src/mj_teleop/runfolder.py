"""Run folders: written whole or not at all, marked, locked, and checked when read back.

A command that writes a folder (``run``, ``analyze``, ``identify``, a sweep's
kept runs) writes it through ``OutputFolder``:

1. before anything runs, the path is checked: not empty, not the working
   folder or one of its parents, and if it exists, either empty or a folder
   this package wrote (it holds ``status.json``, which lists every file the
   package put there; a folder with anything else in it is refused, so
   ``--out .`` or ``--out ~/data`` can never wipe a user's files);
2. a lock beside it (``.NAME.lock``, ``flock``) makes a second writer of the
   same folder fail at once, saying so;
3. everything is written into a hidden sibling ``.NAME.tmp-*``;
4. on success the sibling replaces the folder in two renames, with SIGINT and
   SIGTERM held off in between; on any error or interrupt the sibling is
   removed and the folder is exactly as it was.

``status.json`` is written last and says what the folder holds: the command,
``status`` (``ok``, ``diverged``), a message, the file list, and the build that
made it (``versions``: mj-teleop, mujoco, numpy, scipy, Python, the platform).

``load_run`` reads a run folder back (``render``, ``plot``) and refuses, as a
``RunFolderError`` (exit 2), anything damaged: a truncated or foreign
``trajectory.npz``, a missing, non-numeric or non-finite column, zero ticks, a
``scene.toml`` that is not the one the trajectory was made from.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
import signal
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from mj_teleop.errors import RunFolderError, SceneError

#: The marker of a folder this package wrote, and its description.
STATUS = "status.json"
TRAJECTORY, METRICS, SCENE = "trajectory.npz", "metrics.json", "scene.toml"
#: A run folder's copy of its human trace (scene.toml names it, with its SHA-256).
TRACE_COPY = "human_trace.csv"
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def check_output_path(out: Path | str, flag: str = "--out") -> Path:
    """Check that ``out`` may be (re)written as a whole; return it as a ``Path``.

    Raises:
      SceneError: naming ``flag``, the path and why not.
    """
    if str(out).strip() == "":
        raise SceneError(f"{flag} '': an empty path; give a folder name such as runs/test")
    out = Path(out)
    try:
        absolute = out.resolve()
        cwd = Path.cwd().resolve()
    except OSError as exc:
        raise SceneError(f"{flag} {out}: cannot resolve the path: {exc.strerror}") from None
    if absolute == cwd or absolute in cwd.parents:
        raise SceneError(f"{flag} {out}: is the working folder or one of its parents; "
                         "a run replaces its folder as a whole, so give a new folder name")
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise SceneError(f"{flag} {out}: exists and is not a folder")
    if out.exists():
        _check_replaceable(out, flag)
    parent = absolute.parent
    probe = parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise SceneError(f"{flag} {out}: cannot create it ({probe} is not a writable folder)")
    return out


def _check_replaceable(out: Path, flag: str) -> None:
    """``out`` exists: it must be empty, or hold only what this package wrote there."""
    try:
        present = sorted(p.name for p in out.iterdir())
    except OSError as exc:
        raise SceneError(f"{flag} {out}: cannot list the folder: {exc.strerror}") from None
    if not present:
        return
    if STATUS not in present:
        raise SceneError(f"{flag} {out}: the folder exists, is not empty and was not written "
                         f"by mj-teleop (no {STATUS}); it is left alone: choose a new or "
                         "empty folder")
    ours = set(read_status(out).get("files", [])) | {STATUS}
    foreign = [name for name in present if name not in ours]
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise SceneError(f"{flag} {out}: holds files mj-teleop did not write ({shown}); "
                         "it is left alone: move them or choose another folder")


def read_status(folder: Path) -> dict[str, Any]:
    """The folder's ``status.json`` (``{}`` if it has none).

    Raises:
      RunFolderError: it exists but is not a status file of this package.
    """
    path = Path(folder) / STATUS
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunFolderError(f"{path}: not a readable mj-teleop status file ({exc})") from None
    files = data.get("files") if isinstance(data, dict) else None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise RunFolderError(f"{path}: not an mj-teleop status file (no list of files)")
    return data


def write_status(folder: Path, command: str, status: str, message: str = "",
                 files: Sequence[str] | None = None) -> None:
    """Write ``status.json`` (atomically); ``files`` defaults to what the folder holds."""
    from mj_teleop import __version__
    from mj_teleop.trajectory import atomic_write_text
    from mj_teleop.versions import versions

    folder = Path(folder)
    if files is None:
        files = sorted(p.name for p in folder.iterdir() if p.name != STATUS)
    data = {"mj_teleop": __version__, "command": command, "status": status,
            "message": message, "files": sorted(files), "versions": versions()}
    atomic_write_text(folder / STATUS, json.dumps(data, indent=2) + "\n")


def add_files(folder: Path, names: Sequence[str]) -> None:
    """Record files added to a finished folder (``render``'s video) in its status."""
    data = read_status(folder)
    files = sorted(set(data.get("files", [])) | set(names))
    write_status(folder, data.get("command", "run"), data.get("status", "ok"),
                 data.get("message", ""), files)


@contextlib.contextmanager
def folder_lock(out: Path, flag: str = "--out") -> Iterator[None]:
    """Hold ``.NAME.lock`` beside ``out``; a second holder is refused at once."""
    out = Path(out)
    parent = out.absolute().parent
    parent.mkdir(parents=True, exist_ok=True)
    lock = parent / f".{out.name}.lock"
    fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EACCES):
                raise SceneError(f"{flag} {out}: another mj-teleop command is writing this "
                                 "folder; wait for it to finish or choose another folder") from None
            raise
        try:
            yield
        finally:
            with contextlib.suppress(OSError):
                os.unlink(lock)
    finally:
        os.close(fd)


class OutputFolder:
    """``with OutputFolder(out, "run") as tmp:`` write into ``tmp``; it becomes ``out``.

    The path is checked when the object is made (before the caller computes
    anything).  On leaving the block normally, ``tmp`` replaces ``out``; on an
    exception (an interrupt included) ``tmp`` is removed and ``out`` is as it
    was.
    """

    def __init__(self, out: Path | str, command: str, flag: str = "--out"):
        self.out = check_output_path(out, flag)
        self.command = command
        self.flag = flag
        self.tmp: Path | None = None
        self._lock: contextlib.ExitStack | None = None

    def __enter__(self) -> Path:
        stack = contextlib.ExitStack()
        stack.enter_context(folder_lock(self.out, self.flag))
        try:
            # Under the lock: anything a killed writer left beside the folder is ours.
            parent = self.out.absolute().parent
            for stale in parent.glob(f".{self.out.name}.tmp-*"):
                shutil.rmtree(stale, ignore_errors=True)
            for stale in parent.glob(f".{self.out.name}.old-*"):
                shutil.rmtree(stale, ignore_errors=True)
            if self.out.exists():  # it may have changed since the check
                _check_replaceable(self.out, self.flag)
            self.tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{self.out.name}.tmp-"))
            os.chmod(self.tmp, 0o777 & ~current_umask())
        except BaseException:
            stack.close()
            raise
        self._lock = stack
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.tmp is None or self._lock is None:  # pragma: no cover - misuse
            raise RuntimeError("OutputFolder left without being entered")
        try:
            if exc_type is None:
                self._swap()
            else:
                shutil.rmtree(self.tmp, ignore_errors=True)
        finally:
            self._lock.close()

    def _swap(self) -> None:
        tmp, out = self.tmp, self.out
        old = None
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        try:
            if out.exists():
                old = Path(tempfile.mkdtemp(dir=out.absolute().parent,
                                            prefix=f".{out.name}.old-"))
                os.rename(out, old / "x")
            os.rename(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            if old is not None and not out.exists():
                os.rename(old / "x", out)  # put the previous folder back
            raise
        finally:
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


def current_umask() -> int:
    """The process umask, read without changing it (``os.umask`` would, process-wide)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


# ---------------------------------------------------------------------------
# Writing and reading a run
# ---------------------------------------------------------------------------


def write_run(folder: Path, scene: Any, traj: Any,
              run_metrics: dict[str, Any] | None = None) -> list[str]:
    """Write a run's files into ``folder``: trajectory, scene, metrics (when complete).

    ``run_metrics``: ``metrics.compute(traj)`` if the caller has it already
    (computed here otherwise).  The status is ``write_status``'s, written last.

    A human trace is copied in (``human_trace.csv``) and ``scene.toml`` names
    the copy with its SHA-256, so the folder reproduces the run from any
    working directory.  The trajectory carries the same scene text, which is
    what ``load_run`` checks the folder's ``scene.toml`` against.

    Returns the names written.
    """
    import dataclasses
    import hashlib

    from mj_teleop import metrics
    from mj_teleop.scene import to_toml
    from mj_teleop.trajectory import atomic_write_bytes, atomic_write_text

    folder = Path(folder)
    names = []
    trace_file = None
    if scene.human.profile == "trace":
        raw = scene.trace_path().read_bytes()
        atomic_write_bytes(folder / TRACE_COPY, raw)
        trace_file = (TRACE_COPY, hashlib.sha256(raw).hexdigest())
        names.append(TRACE_COPY)
    text = to_toml(scene, trace_file)
    dataclasses.replace(traj, scene_toml=text).save(folder / TRAJECTORY)
    atomic_write_text(folder / SCENE, text)
    names += [TRAJECTORY, SCENE]
    if traj.complete:
        m = run_metrics if run_metrics is not None else metrics.compute(traj)
        atomic_write_text(folder / METRICS, json.dumps(m, indent=2) + "\n")
        names.append(METRICS)
    return names


def load_run(run_dir: Path | str) -> tuple[Any, Any]:
    """Read a run folder's scene and trajectory, refusing a damaged folder.

    Returns:
      ``(scene, trajectory)``.

    Raises:
      RunFolderError: naming the folder, the file and the problem.
    """
    from mj_teleop.scene import load_scene
    from mj_teleop.trajectory import Trajectory

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunFolderError(f"{run_dir}: no such run folder")
    npz, toml = run_dir / TRAJECTORY, run_dir / SCENE
    for f in (npz, toml):
        if not f.is_file():
            raise RunFolderError(f"{run_dir}: no {f.name} (expected a folder written by "
                                 "mj-teleop run)")
    traj = Trajectory.load(npz)
    try:
        scene = load_scene(toml)
    except SceneError as exc:
        raise RunFolderError(f"{run_dir}: its {SCENE} does not load: {exc}") from None
    text = toml.read_text(encoding="utf-8")
    if traj.scene_toml and traj.scene_toml != text:
        raise RunFolderError(f"{toml}: is not the scene {npz.name} was made from (edited or "
                             "replaced after the run); the trajectory's own copy differs")
    sim = scene.sim
    step = sim.tick * sim.log_every
    n = len(traj)
    expected = sim.n_logged
    if n > expected or (traj.complete and n != expected):
        raise RunFolderError(f"{npz}: {n} ticks, but {SCENE} gives {expected} "
                             f"(sim.duration / (control tick * sim.log_every))")
    if n > 1 and abs(float(traj.t[1] - traj.t[0]) - step) > 1e-9 * step:
        raise RunFolderError(f"{npz}: ticks {float(traj.t[1] - traj.t[0]):g} s apart, but "
                             f"{SCENE} gives {step:g} s (control tick * sim.log_every)")
    return scene, traj
