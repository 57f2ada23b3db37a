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
   removed and the folder is exactly as it was, and so is everything above it:
   a parent folder the command made for it (``--out n1/n2/run``) is removed
   again.

What the operating system refuses while the folder is checked, locked, written
or swapped (a full disk, a read-only file system, a name too long, a path the
kernel does not allow) is an ``OutputError`` (exit 2) naming the flag, the
path, the file and the errno's meaning (``os_error_text``), raised after the
clean-up above; never a traceback.

``status.json`` is written last and says what the folder holds: the command,
``status`` (``ok``, ``diverged``), a message, the file list, and the build that
made it (``versions``: mj-teleop, mujoco, numpy, scipy, Python, the platform).

``load_run`` reads a run folder back (``render``, ``plot``, ``compare --runs``, the
paper's runs: every reader) and refuses, as a ``RunFolderError`` (exit 2), anything
damaged: a truncated or foreign ``trajectory.npz``, a missing, non-numeric or
non-finite column, a column of another shape than the folder's scene gives (its
joints), zero ticks, a ``scene.toml`` that is not the one the trajectory was made
from.  ``read_metrics`` reads ``metrics.json`` (``compare --runs``), ``read_status``
``status.json``, each checked likewise.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import fcntl
import json
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from mj_teleop import interrupts
from mj_teleop.errors import (
    MjTeleopError,
    OutputError,
    RunFolderError,
    SceneError,
    os_error_text,
)

__all__ = ["add_files", "capture_files", "check_output_path", "folder_lock", "load_run",
           "make_parents", "output_errors", "OutputFolder", "planned_copies", "read_metrics",
           "read_status",
           "remove_made", "STATUS", "write_run", "write_status"]

#: The marker of a folder this package wrote, and its description.
STATUS = "status.json"
TRAJECTORY, METRICS, SCENE = "trajectory.npz", "metrics.json", "scene.toml"
#: A run folder's copies of the files its scene reads (scene.toml names them, with their
#: SHA-256): the human trace, the channel's delay trace (one per direction if they differ).
TRACE_COPY = "human_trace.csv"
CHANNEL_TRACE_COPY = "channel_trace{}.csv"
#: The folder of a run's copy of a user's MJCF pair (``arms.model = "mjcf"``): each MJCF
#: file with every file it reads (includes, meshes, textures), laid out as they lie
#: relative to each other; under ``master/`` and ``slave/`` when the arms are two files.
ARMS_COPY = "arms"
#: A user's model reading more bytes than this (its MJCF files and every file they read),
#: or naming a file by an absolute path, is not copied: scene.toml names its files where
#: they are, each pinned by its SHA-256 (``arms.reads_sha256`` those the MJCF files read),
#: and ``arms/FILES.sha256`` lists every file it reads with its SHA-256 (the format
#: ``sha256sum -c`` checks).
MAX_ARMS_COPY_BYTES = 64 << 20
ARMS_MANIFEST = "FILES.sha256"
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def output_errors(flag: str, target: Path | str, left: str = "nothing was written"
                  ) -> Iterator[None]:
    """Turn an ``OSError`` raised in the block into an ``OutputError`` naming ``flag``,
    ``target``, the file, the errno's meaning and ``left`` (what remains); one of
    mj-teleop's own errors that is an ``OSError`` too (``bridge.PeerError``: a socket,
    not the output) already says what it is and passes as it is."""
    try:
        yield
    except MjTeleopError:
        raise
    except OSError as exc:
        shown = exc
        if exc.filename and os.path.abspath(exc.filename) == os.path.abspath(target):
            shown = OSError(exc.errno, exc.strerror)  # the file is the target: said once
        name = f"{flag} {target}" if flag else str(target)
        raise OutputError(f"{name}: the system refused to write it: "
                          f"{os_error_text(shown)}; {left}", exc) from None


def make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return the folders made, outermost first
    (for ``remove_made`` to take back)."""
    missing = []
    p = Path(os.path.abspath(folder))
    while not p.exists():
        missing.append(p)
        if p == p.parent:
            break
        p = p.parent
    made: list[Path] = []
    try:
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:  # made meanwhile by another process: not ours to remove
                continue
            made.append(d)
    except BaseException:
        remove_made(made)
        raise
    return made


def remove_made(made: Sequence[Path]) -> None:
    """Remove the folders ``make_parents`` made, innermost first, each only if empty."""
    for d in reversed(made):
        try:
            d.rmdir()
        except OSError:
            return


def check_output_path(out: Path | str, flag: str = "--out") -> Path:
    """Check that ``out`` may be (re)written as a whole; return it as a ``Path``.

    Raises:
      SceneError: naming ``flag``, the path and why not.
      OutputError: the system refused to look at the path (a name too long, ...).
    """
    if str(out).strip() == "":
        raise SceneError(f"{flag} '': an empty path; give a folder name such as runs/test")
    out = Path(out)
    with output_errors(flag, out, "nothing was written"):
        return _check_output_path(out, flag)


def _check_output_path(out: Path, flag: str) -> Path:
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
    data = _read_json(path, "status")
    files = data.get("files") if isinstance(data, dict) else None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise RunFolderError(f"{path}: not an mj-teleop status file (no list of files)")
    return data


def read_metrics(folder: Path) -> dict[str, Any]:
    """The folder's ``metrics.json`` (``{}`` if it has none: a run that diverged), checked:
    a JSON object of metric names to what ``metrics.compute`` writes, a finite number, a
    boolean or null (a metric the run cannot give), text for ``metrics.TEXT_KEYS`` (the
    verdict one of ``metrics.VERDICTS``).

    Raises:
      RunFolderError: naming the file, the key, the value and what is accepted; it is
        not valid JSON, not an object, or a value is a string (but for the text
        metrics), a list, an object, NaN or an infinity.
    """
    import math

    from mj_teleop._text import excerpt
    from mj_teleop.metrics import TEXT_KEYS, VERDICTS

    path = Path(folder) / METRICS
    if not path.exists():
        return {}
    data = _read_json(path, "metrics")
    if not isinstance(data, dict):
        raise RunFolderError(f"{path}: holds a JSON {_json_kind(data)} "
                             f"({excerpt(data, 40)}); expected an object of metric names "
                             "to values")
    for key, value in data.items():
        if isinstance(value, bool) or value is None:
            continue
        if key in TEXT_KEYS:
            if not isinstance(value, str) or (key == "contact_verdict"
                                              and value not in VERDICTS):
                raise RunFolderError(
                    f"{path}: {key} = {excerpt(value, 40)}: expected "
                    + (" or ".join(f"{v!r}" for v in VERDICTS) if key == "contact_verdict"
                       else "a string") + ", or null")
            continue
        if not isinstance(value, (int, float)):
            raise RunFolderError(f"{path}: {key} = {excerpt(value, 40)}: a JSON "
                                 f"{_json_kind(value)}; expected a number, true, false "
                                 "or null")
        if not math.isfinite(value):
            raise RunFolderError(f"{path}: {key} = {json.dumps(value)}: not finite; expected "
                                 "a finite number, or null for a metric the run cannot give")
    return data


def _read_json(path: Path, what: str) -> Any:
    """The JSON in ``path``, a run folder's ``what`` file (``status``, ``metrics``): read
    as a user's file (a regular file, at most ``MAX_TEXT_BYTES``), UTF-8, valid JSON.

    Raises:
      RunFolderError: naming the file and where it stops being any of those.
    """
    from mj_teleop._text import MAX_TEXT_BYTES, read_user_file

    try:
        return json.loads(read_user_file(path, str(path), MAX_TEXT_BYTES).decode("utf-8"))
    except SceneError as exc:
        raise RunFolderError(f"{exc}; not a readable mj-teleop {what} file") from None
    except UnicodeDecodeError as exc:
        raise RunFolderError(f"{path}: not UTF-8 ({exc.reason} at byte {exc.start}); not a "
                             f"readable mj-teleop {what} file") from None
    except json.JSONDecodeError as exc:
        raise RunFolderError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}, "
                             f"column {exc.colno}); not a readable mj-teleop {what} file "
                             "(truncated or edited?)") from None


def _json_kind(value: Any) -> str:
    """What JSON calls ``value``'s type (a string, an array, an object, ...)."""
    return {str: "string", list: "array", dict: "object"}.get(type(value), type(value).__name__)


def write_status(folder: Path, command: str, status: str, message: str = "",
                 files: Sequence[str] | None = None, **extra: Any) -> None:
    """Write ``status.json`` (atomically); ``files`` defaults to what the folder holds;
    ``extra``: more fields (a sweep's ``sweep_toml_sha256``)."""
    from mj_teleop.files import atomic_write_text
    from mj_teleop.versions import VERSION as __version__
    from mj_teleop.versions import versions

    folder = Path(folder)
    if files is None:
        files = sorted(p.name for p in folder.iterdir() if p.name != STATUS)
    data = {"mj_teleop": __version__, "command": command, "status": status,
            "message": message, "files": sorted(files), "versions": versions(), **extra}
    atomic_write_text(folder / STATUS, json.dumps(data, indent=2) + "\n")


def add_files(folder: Path, names: Sequence[str]) -> None:
    """Record files added to a finished folder (``render``'s video) in its status."""
    data = read_status(folder)
    files = sorted(set(data.get("files", [])) | set(names))
    kept = {k: v for k, v in data.items() if k not in (
        "mj_teleop", "command", "status", "message", "files", "versions")}
    write_status(folder, data.get("command", "run"), data.get("status", "ok"),
                 data.get("message", ""), files, **kept)


@contextlib.contextmanager
def folder_lock(out: Path, flag: str = "--out") -> Iterator[None]:
    """Hold ``.NAME.lock`` beside ``out``; a second holder is refused at once.

    The parent folders it makes for the lock are removed again if the block
    raises (an error or an interrupt), so a failed command leaves nothing above
    its folder either.
    """
    out = Path(out)
    parent = out.absolute().parent
    lock = parent / f".{out.name}.lock"
    made: list[Path] = []
    try:
        with output_errors(flag, out):
            made = make_parents(parent)
            fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o666)
    except BaseException:
        remove_made(made)
        raise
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
    except BaseException:
        os.close(fd)
        fd = -1
        remove_made(made)
        raise
    finally:
        if fd >= 0:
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
        parent = self.out.absolute().parent
        locked = False
        try:
            stack.enter_context(folder_lock(self.out, self.flag))
            locked = True
            stack.enter_context(output_errors(self.flag, self.out))
            # Under the lock: anything a killed writer left beside the folder is ours.
            for stale in parent.glob(f".{self.out.name}.tmp-*"):
                shutil.rmtree(stale, ignore_errors=True)
            for stale in parent.glob(f".{self.out.name}.old-*"):
                shutil.rmtree(stale, ignore_errors=True)
            if self.out.exists():  # it may have changed since the check
                _check_replaceable(self.out, self.flag)
            self.tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{self.out.name}.tmp-"))
            os.chmod(self.tmp, 0o777 & ~current_umask())
        except BaseException:
            # A signal may land after mkdtemp made the folder and before self.tmp
            # names it: under the lock, every temporary beside `out` is ours.
            if locked:
                for made in parent.glob(f".{self.out.name}.tmp-*"):
                    shutil.rmtree(made, ignore_errors=True)
            self.tmp = None
            stack.__exit__(*sys.exc_info())
            raise
        self._lock = stack
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> bool:
        if self.tmp is None or self._lock is None:  # pragma: no cover - misuse
            raise RuntimeError("OutputFolder left without being entered")
        # The lock's stack sees how the block ended: an OSError becomes an OutputError,
        # and a failure takes back the parent folders the lock made.
        if exc_type is None:
            try:
                interrupts.raise_if_pending()  # a signal some callback swallowed: keep `out`
                self._swap()
            except BaseException:
                shutil.rmtree(self.tmp, ignore_errors=True)
                if not self._lock.__exit__(*sys.exc_info()):
                    raise
                return False  # pragma: no cover - the stack suppresses nothing
            self._lock.__exit__(None, None, None)
            return False
        shutil.rmtree(self.tmp, ignore_errors=True)
        return bool(self._lock.__exit__(exc_type, exc, tb))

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
            interrupts.wrote(out)  # an interrupt from here on says so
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

    Every file the scene reads (``Scene.outside_files``: a human trace, the
    channel's delay traces, a user's MJCF pair with its meshes) is copied in and
    ``scene.toml`` names the copy with its SHA-256 (``capture_files``; an MJCF pair
    larger than ``MAX_ARMS_COPY_BYTES`` is named where it is, pinned, and listed in
    ``arms/FILES.sha256``), so the folder reproduces the run from any
    working directory, whatever happens to the originals.  The trajectory
    carries the same scene text, which is what ``load_run`` checks the folder's
    ``scene.toml`` against.

    Returns the names written.
    """
    import dataclasses

    from mj_teleop import metrics
    from mj_teleop.files import atomic_write_text
    from mj_teleop.scene import to_toml

    folder = Path(folder)
    captured, names = capture_files(folder, scene)
    text = to_toml(scene, captured)
    dataclasses.replace(traj, scene_toml=text).save(folder / TRAJECTORY)
    atomic_write_text(folder / SCENE, text)
    names += [TRAJECTORY, SCENE]
    if traj.complete:
        m = run_metrics if run_metrics is not None else metrics.compute(traj)
        atomic_write_text(folder / METRICS, json.dumps(m, indent=2) + "\n")
        names.append(METRICS)
    return names


def planned_copies(scene: Any) -> dict[str, tuple[str, str, Path]]:
    """Where ``capture_files`` copies each file the scene reads: ``{key: (copy's name,
    sha256, the file)}`` (``human_trace.csv``; ``channel_trace.csv``, or one a direction
    when the directions read different files; a user's MJCF pair and what it reads under
    ``arms/``, ``_arms_copies``; an empty name: not copied).  The SHA-256 is of the
    copy's bytes: an MJCF file naming a file by absolute path is copied with that value
    made relative (``absolute_rewrites``)."""
    return _planned(scene)[0]


def _planned(scene: Any) -> tuple[dict[str, tuple[str, str, Path]], dict[str, bytes],
                                  list[str]]:
    """``planned_copies``, the copies' bytes that are not the files' (by path), and the
    folders below the run folder the copies need besides their files' own."""
    import hashlib

    from mj_teleop.scene import file_sha256

    files = scene.outside_files()
    channel = {p for k, p in files.items() if k.startswith("channel.trace.")}
    arms, texts, dirs = _arms_copies({k: p for k, p in files.items() if k.startswith("arms.")})
    out = {}
    for key, path in files.items():
        if key == "human.file":
            name = TRACE_COPY
        elif key in arms:
            name = arms[key]
        else:
            name = CHANNEL_TRACE_COPY.format("" if len(channel) <= 1
                                             else "_" + key.rsplit(".", 1)[1])
        text = texts.get(str(path)) if name else None
        sha = hashlib.sha256(text).hexdigest() if text is not None else file_sha256(path, key)
        out[key] = (name, sha, path)
    return out, texts, dirs


def _arms_copies(files: dict[str, Path]) -> tuple[dict[str, str], dict[str, bytes], list[str]]:
    """The copies' names of a user's MJCF pair's files (``Scene.outside_files``'
    ``arms.file``, ``arms.file:<asset>``, ...): ``arms/`` (``arms/master/``, ``arms/slave/``
    for two different files) and each file's path below the folder that holds the MJCF,
    all it reads and the folders it resolves them in; with the copies' bytes of the MJCF
    files that name a file or folder by absolute path (``absolute_rewrites``: the value
    made relative, so the copy reads the copies) and those folders.  Every name empty
    when the files are more than ``MAX_ARMS_COPY_BYTES``, or when an absolute value
    cannot be rewritten (the copy would read the original): pinned where they are."""
    from mj_teleop.plant.arms import absolute_rewrites

    xml = {k: p for k, p in files.items() if ":" not in k}
    plans = ({k: absolute_rewrites(k.removeprefix("arms."), str(p)) for k, p in xml.items()}
             if sum(os.path.getsize(p) for p in set(files.values())) <= MAX_ARMS_COPY_BYTES
             else None)
    if plans is None or any(v is None for v in plans.values()):
        # too large, or a copy would still read files where they are: pinned there
        return dict.fromkeys(files, ""), {}, []
    out: dict[str, str] = {}
    texts: dict[str, bytes] = {}
    dirs: list[str] = []
    for key in xml:
        rewritten, through = plans[key]
        group = {k: p for k, p in files.items() if k == key or k.startswith(f"{key}:")}
        root = os.path.commonpath([os.path.dirname(p) for p in group.values()] + list(through))
        side = "" if len(set(xml.values())) == 1 else key.split(".")[1].split("_")[0] + "/"
        for k, p in group.items():
            out[k] = f"{ARMS_COPY}/{side}{Path(os.path.relpath(p, root)).as_posix()}"
        texts.update(rewritten)
        dirs += [f"{ARMS_COPY}/{side}{Path(os.path.relpath(d, root)).as_posix()}"
                 for d in through]
    return out, texts, dirs


def capture_files(folder: Path, scene: Any) -> tuple[dict[str, tuple[str, str]], list[str]]:
    """Copy every file the scene reads into ``folder``; return ``to_toml``'s ``captured``
    (``{key: (copy's name, sha256)}``) and the names written (a user's MJCF pair: the
    folder ``arms``, and when it is too large to copy, its files where they are and
    ``arms/FILES.sha256``)."""
    from mj_teleop._text import MAX_TRACE_BYTES, read_user_file
    from mj_teleop.files import atomic_write_bytes, atomic_write_text

    captured: dict[str, tuple[str, str]] = {}
    names: list[str] = []
    written: set[str] = set()
    manifest: dict[str, str] = {}
    planned, texts, dirs = _planned(scene)
    for key, (name, sha, path) in planned.items():
        if not name:  # a model not copied: named where it is, pinned
            manifest[str(path)] = sha
            captured[key] = (str(path), sha)
            continue
        if name not in written:
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            data = texts.get(str(path))
            if data is None:
                data = read_user_file(path, f"{key} = {str(path)!r}", MAX_TRACE_BYTES)
            atomic_write_bytes(folder / name, data)
            written.add(name)
            top = name.split("/")[0]
            if top not in names:
                names.append(top)
        captured[key] = (name, sha)
    for d in dirs:  # a folder a rewritten value passes through ("../" from it)
        (folder / d).mkdir(parents=True, exist_ok=True)
    if manifest:
        (folder / ARMS_COPY).mkdir(exist_ok=True)
        atomic_write_text(folder / ARMS_COPY / ARMS_MANIFEST,
                          "".join(f"{sha}  {p}\n" for p, sha in manifest.items()))
        if ARMS_COPY not in names:
            names.append(ARMS_COPY)
    return captured, names


def scene_name(folder: Path | str) -> str | None:
    """The name of the scene a run folder was made from, as its ``status.json`` records
    it (``"scene"``; ``write_status(..., scene=scene.name)``), or None for a folder that
    records none (written before it was recorded, or by a command that does not):
    ``load_run`` then names the scene after the folder.

    Raises:
      RunFolderError: the field is there but not a name: not text, empty, longer than
        ``NAME_MAX`` characters or holding a control character.
    """
    from mj_teleop._text import excerpt

    name = read_status(Path(folder)).get("scene")
    if name is None:
        return None
    if not (isinstance(name, str) and name.strip() and len(name) <= NAME_MAX
            and name.isprintable()):
        raise RunFolderError(f"{Path(folder) / STATUS}: \"scene\" is {excerpt(name)}; "
                             f"expected the name of the scene the run was made from (text, "
                             f"1 to {NAME_MAX} printable characters)")
    return name


#: The longest scene name a run folder's status records.
NAME_MAX = 200


def load_run(run_dir: Path | str) -> tuple[Any, Any]:
    """Read a run folder's scene and trajectory, refusing a damaged folder.

    The one reader of a run folder (``render``, ``plot``, ``compare --runs``, the paper's
    runs): the scene first, then every column of the trajectory against it
    (``Trajectory.load`` with the scene's joints: (ticks,) for the single-link pair,
    (ticks, n) for arms with n joints, with the tips (ticks, 3); numeric, finite, ``t``
    increasing), then the ticks against the scene's duration and step.

    Returns:
      ``(scene, trajectory)``.

    Raises:
      RunFolderError: naming the folder, the file, the column or key, what it holds
        and what is expected.
    """
    from mj_teleop.scene import load_scene
    from mj_teleop.scene.blocks import arm_model
    from mj_teleop.trajectory import Trajectory

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunFolderError(f"{run_dir}: no such run folder")
    npz, toml = run_dir / TRAJECTORY, run_dir / SCENE
    for f in (npz, toml):
        if not f.is_file():
            raise RunFolderError(f"{run_dir}: no {f.name} (expected a folder written by "
                                 "mj-teleop run)")
    try:
        scene = load_scene(toml)
        joint_shape = (arm_model(scene).n,) if scene.arms.jointed else ()
    except SceneError as exc:
        raise RunFolderError(f"{run_dir}: its {SCENE} does not load: {exc}") from None
    traj = Trajectory.load(npz, joint_shape)
    name = scene_name(run_dir)  # a folder that records none: named after the folder
    scene = dataclasses.replace(scene, name=name if name is not None
                                else run_dir.absolute().name)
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
