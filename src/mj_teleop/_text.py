"""Reading users' files and quoting them in messages: one home for every reader.

``read_user_file`` is the one door a user's file comes in by (scene files,
traces, a sweep's files, a run folder's status): a regular file of at most a
stated size, or a ``SceneError`` naming it.  A named pipe, a device (a
symlink to ``/dev/zero``), a socket or a folder is refused before a byte is
read, so nothing hangs or fills memory; the size is checked on the open file
and again while reading (a file may grow).

Pure standard library.
"""

from __future__ import annotations

import csv
import io
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mj_teleop.errors import SceneError, os_error_text

#: What a file that is not a regular file is, for messages.
_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))

#: Size limits (bytes) of the files users give; each reader names its own.
MAX_TEXT_BYTES = 1 << 20        # a scene, a sweep.toml, a status.json: a few kB
MAX_TRACE_BYTES = 256 << 20     # a trace: 10^7 rows of two numbers
MAX_TABLE_BYTES = 1 << 30       # a sweep.csv read back by --resume
MAX_MODEL_BYTES = 256 << 20     # a user's MJCF or a file it reads (OpenArm's largest mesh: 8 MB)


def _not_regular(mode: int) -> str | None:
    if stat.S_ISREG(mode):
        return None
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _unreadable(where: str, what: str, exc: OSError) -> SceneError:
    reason = "no such file" if isinstance(exc, FileNotFoundError) else os_error_text(exc)
    return SceneError(f"{where}: cannot read {what}: {reason}")


def check_regular_file(path: str | Path, where: str, what: str = "the file") -> int:
    """``path`` is a regular file (after symlinks); return its size.

    Raises:
      SceneError: ``where``: no such file, not a regular file (saying what it is).
    """
    try:
        st = os.stat(path)
    except OSError as exc:
        raise _unreadable(where, what, exc) from None
    kind = _not_regular(st.st_mode)
    if kind:
        raise SceneError(f"{where}: {what} is {kind}, not a regular file")
    return st.st_size


def read_user_file(path: str | Path, where: str, limit: int, what: str = "the file") -> bytes:
    """The bytes of a user's regular file of at most ``limit`` bytes; messages start with
    ``where`` and call the file ``what``.

    Raises:
      SceneError: missing, unreadable, not a regular file, or larger than ``limit``.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise _unreadable(where, what, exc) from None
    try:
        st = os.fstat(fd)
        kind = _not_regular(st.st_mode)
        if kind:
            raise SceneError(f"{where}: {what} is {kind}, not a regular file")
        if st.st_size > limit:
            raise SceneError(f"{where}: {what} is {st.st_size} bytes, too large (at most "
                             f"{limit} bytes)")
        parts, n = [], 0
        while n <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - n))
            if not chunk:
                break
            parts.append(chunk)
            n += len(chunk)
        if n > limit:
            raise SceneError(f"{where}: {what} grew past {limit} bytes while being read")
        return b"".join(parts)
    except OSError as exc:
        raise _unreadable(where, what, exc) from None
    finally:
        os.close(fd)


def read_pinned_file(path: str | Path, where: str, limit: int, what: str, sha256: str,
                     sha_key: str) -> bytes:
    """``read_user_file``, and when ``sha256`` is given, the check that these are the bytes
    it was pinned to (the key ``sha_key`` a run folder's scene.toml records).

    Raises:
      SceneError: as ``read_user_file``; or the file changed since it was pinned.
    """
    import hashlib

    raw = read_user_file(path, where, limit, what)
    if sha256:
        got = hashlib.sha256(raw).hexdigest()
        if got != sha256:
            raise SceneError(f"{where}: {what} changed since the scene was written (its "
                             f"SHA-256 is {got[:12]}..., {sha_key} is {excerpt(sha256, 20)});"
                             f" restore it or clear {sha_key}")
    return raw


def excerpt(value: Any, limit: int = 60) -> str:
    """A short printable ``repr`` of a user's value, for error messages."""
    text = "".join(ch if ch.isprintable() else "?" for ch in repr(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


def refuse_jointed(scene: Any, what: str, why: str, instead: str) -> None:
    """Refuse a scene of arms with many joints (``arms.model`` other than ``single``) for
    ``what`` (a command, a flag), which takes the single-link pair only (``why``): a
    ``SceneError`` naming the scene file, the field, its value, what is accepted and
    ``instead`` (what does take the scene).  A single-link scene (or None) passes."""
    arms = getattr(scene, "arms", None)
    if arms is None or not arms.jointed:
        return
    raise SceneError(f"{scene.path or scene.name}: arms.model = {excerpt(arms.model)}: {what} "
                     f"supports arms.model = 'single' only ({why}); {instead}")


def row_excerpt(row: list[str], limit: int = 40) -> str:
    """A CSV row as it was written, made printable and cut at ``limit`` characters."""
    text = "".join(c if c.isprintable() else "?" for c in ",".join(row))
    return repr(text if len(text) <= limit else text[:limit] + "...")


def is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def csv_rows(path: Path, where: str, raw: bytes | None = None) -> Iterator[tuple[int, list[str]]]:
    """The non-blank rows of a CSV file as (1-based row number, cells); a BOM is not data.

    Raises:
      SceneError: ``where``: the file cannot be read or is not text.
    """
    if raw is None:
        raw = read_user_file(path, where, MAX_TRACE_BYTES)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise SceneError(f"{where}: not a text CSV file") from None
    if "\x00" in text:
        raise SceneError(f"{where}: not a text CSV file (it holds NUL bytes)")
    try:
        for i, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1):
            if row and any(c.strip() for c in row):
                yield i, row
    except csv.Error as exc:
        raise SceneError(f"{where}: not a readable CSV file ({exc})") from None
