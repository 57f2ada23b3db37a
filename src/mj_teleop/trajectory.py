"""A closed-loop run as data: equal-length columns, validated, saved byte-for-byte reproducibly.

Compute first, then present (STYLE.md §4): ``simulate.run`` returns a
``Trajectory``; metrics, the CLI's files, video and rerun consume it.

Columns (index k is tick k, time t_k = k dt; states are at the start of the step)::

    t                 time (s)
    x_m, x_s          joint angles (rad), positive toward the wall
    v_m, v_s          joint velocities (rad/s)
    x_m_T, x_s_T      the master angle as received at the slave (x_m delayed by T1),
                      the slave angle as received at the master (x_s delayed by T2)
    v_m_T, v_s_T      the same for the velocities
    u_m, u_s          the control torque actually applied over the step (N·m)
    f_h               the human torque applied over the step (N·m), eq. (1)
    f_h_hat           the master observer's estimate used in the step, eqs. (5)-(7)
    f_e               the torque MuJoCo's contact exerts on the slave, opposing +x, eq. (2)
    f_e_hat           the slave observer's estimate used in the step
    f_e_hat_T         f_e_hat as received at the master (delayed by T2)
    f_h_hat_T         f_h_hat as received at the slave (delayed by T1)
    s_m, s_s          the sliding variables s1, s2 of eqs. (16), (25) (0 for pd)
    wall_x            the wall plate's displacement (m)
    contact           bool: the contact exerted a force over the step
    delay_m2s         the age (s) of the master→slave packet the slave uses at the tick:
                      (k - its send tick) dt; the sender's state before the run counts
                      as sent at tick -1 (``channel.Link.age``; T1 over the constant channel)
    delay_s2m         the same for the slave→master packet the master uses (T2)
    fresh_m2s         bool: the slave received a newer packet at this tick (``Link.fresh``)
    fresh_s2m         bool: the same at the master

Besides the columns, a run's trajectory carries ``packets``, per direction
d in (m2s, s2m), one entry per packet sent during the run, in send order::

    packet_send_<d>   int64, the tick it was sent
    packet_fate_<d>   int8, ``PACKET_FATES``: 0 used (the receiver held it at some
                      tick), 1 lost (the loss model or the trace dropped it),
                      2 stale (it arrived within the run but never was the newest
                      packet the receiver had: overtaken, out of order), 3 late (not
                      arrived by the run's last tick)

``metrics.py`` derives the channel's statistics from them.  A trajectory built
without them (by hand, or saved before they existed) has ``packets == {}``.
"""

from __future__ import annotations

import contextlib
import io
import zipfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mj_teleop.channel import DIRECTIONS
from mj_teleop.files import atomic_write_bytes

__all__ = ["ARM_COLUMNS", "AXES", "BOOL_COLUMNS", "CHANNEL_COLUMNS", "COLUMNS", "JOINT_COLUMNS",
           "open_npz", "PACKET_ARRAYS", "PACKET_FATES", "TASK_COLUMNS",
           "Trajectory", "UNITS", "Widths", "column_shape"]

_D = tuple(DIRECTIONS.values())  # ("m2s", "s2m")
#: The columns the channel's links give (computed from their records, not per tick).
CHANNEL_COLUMNS: tuple[str, ...] = (*(f"delay_{d}" for d in _D), *(f"fresh_{d}" for d in _D))
#: The columns every trajectory carries, in file order.
COLUMNS: tuple[str, ...] = (
    "t", "x_m", "x_s", "v_m", "v_s", "x_m_T", "x_s_T", "v_m_T", "v_s_T", "u_m", "u_s",
    "f_h", "f_h_hat", "f_e", "f_e_hat", "f_h_hat_T", "f_e_hat_T", "s_m", "s_s", "wall_x",
    "contact", "channel_energy", *CHANNEL_COLUMNS,
)
#: The columns with one entry a joint: (ticks,) on the single-link pair, (ticks, n) on
#: arms with many joints (issue 19), whose u_m, u_s are the laws' torques.
JOINT_COLUMNS: tuple[str, ...] = (
    "x_m", "x_s", "v_m", "v_s", "x_m_T", "x_s_T", "v_m_T", "v_s_T", "u_m", "u_s",
    "f_h", "f_h_hat", "f_e", "f_e_hat", "f_h_hat_T", "f_e_hat_T", "s_m", "s_s",
)
#: What a run of arms with many joints adds, in file order: the tips (m, world, (ticks, 3)),
#: the operator's force at the master's tip and the slave's force on the wall (N, world,
#: (ticks, 3); ``f_tip_h`` zeros for an operator in joint space, ``arms.push_joints``,
#: whose torque along w is ``f_h``), and each motor's compensation torque h (N·m,
#: (ticks, n)).
ARM_COLUMNS: tuple[str, ...] = ("tip_m", "tip_s", "f_tip_h", "f_tip_e", "h_m", "h_s")
#: The columns with one entry a joint on arms with many joints (the exports' ``joint``).
_PER_JOINT: tuple[str, ...] = (*JOINT_COLUMNS, "h_m", "h_s")
#: Arms coupled in task space (issue 32, ``arms.coupling = "task"``): the per-joint
#: columns of the master (one a master joint) and of the slave (one a slave joint); the
#: packets' columns and the laws' sliding variables are one an axis.
_MASTER_SIDE = ("x_m", "v_m", "u_m", "f_h", "f_h_hat", "h_m")
_SLAVE_SIDE = ("x_s", "v_s", "u_s", "f_e", "f_e_hat", "h_s")
#: What a task-space run adds, in file order: the tools along the axes (m; the master's
#: its own, not scaled), the master's in the slave's coordinates (``y_m`` = o + α p_m,
#: what it sends; m), their velocities (m/s), the estimates at the tools (N, J⁺ᵀ τ̂:
#: F_h_hat the operator's on the master, F_e_hat the environment's on the slave, each
#: positive as f_h, f_e are), the laws' forces at the tools (N, as applied), each
#: (ticks, d); each tool Jacobian's least singular value (m/rad) and the clutch engaged
#: (bool), each (ticks,).
TASK_COLUMNS: tuple[str, ...] = ("p_m", "p_s", "y_m", "pd_m", "pd_s", "F_h_hat", "F_e_hat", "F_m",
                                 "F_s", "sigma_m", "sigma_s", "engaged")
_TASK_SCALARS = ("sigma_m", "sigma_s", "engaged")


@dataclass(frozen=True)
class Widths:
    """The per-entry widths of a task-space run's columns (``TASK_COLUMNS``): the
    master's joints, the slave's, the task axes."""

    m: int
    s: int
    d: int

    @classmethod
    def of(cls, columns: Mapping[str, np.ndarray]) -> Widths | None:
        """A trajectory's widths when it is a task-space run's (it has ``p_m``), else
        None."""
        if "p_m" not in columns:
            return None
        shape = lambda c: columns[c].shape[1] if columns[c].ndim == 2 else 0  # noqa: E731
        return cls(shape("x_m"), shape("x_s"), shape("p_m"))
#: The Cartesian columns' axes (world frame; the exports' ``axis``).
AXES: tuple[str, ...] = ("x", "y", "z")
#: The boolean columns.
BOOL_COLUMNS: tuple[str, ...] = ("contact", *(f"fresh_{d}" for d in _D), "engaged")
#: The per-packet arrays (``Trajectory.packets``), per direction.
PACKET_ARRAYS: tuple[str, ...] = tuple(f"packet_{a}_{d}" for d in _D for a in ("send", "fate"))
#: ``packet_fate_<d>`` codes.
PACKET_FATES: tuple[str, ...] = ("used", "lost", "stale", "late")

#: The unit of each column (``to_pandas``/``to_xarray`` put them in ``attrs``).
UNITS: dict[str, str] = {
    "t": "s", "x_m": "rad", "x_s": "rad", "v_m": "rad/s", "v_s": "rad/s",
    "x_m_T": "rad", "x_s_T": "rad", "v_m_T": "rad/s", "v_s_T": "rad/s",
    "u_m": "N*m", "u_s": "N*m", "f_h": "N*m", "f_h_hat": "N*m", "f_e": "N*m",
    "f_e_hat": "N*m", "f_h_hat_T": "N*m", "f_e_hat_T": "N*m",
    "s_m": "N*m*s", "s_s": "N*m*s", "wall_x": "m", "contact": "1", "channel_energy": "J",
    "delay_m2s": "s", "delay_s2m": "s", "fresh_m2s": "1", "fresh_s2m": "1",
    "tip_m": "m", "tip_s": "m", "f_tip_h": "N", "f_tip_e": "N", "h_m": "N*m", "h_s": "N*m",
    "p_m": "m", "p_s": "m", "y_m": "m", "pd_m": "m/s", "pd_s": "m/s", "F_h_hat": "N",
    "F_e_hat": "N", "F_m": "N", "F_s": "N", "sigma_m": "m/rad", "sigma_s": "m/rad", "engaged": "1",
}

# A fixed timestamp makes the zip bytes depend on the data only.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class Trajectory:
    """The columns of one run (``COLUMNS``), the scene TOML that made it, and its
    packets (``PACKET_ARRAYS``, or empty)."""

    columns: Mapping[str, np.ndarray]
    scene_toml: str = ""
    complete: bool = True
    packets: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        missing = [c for c in COLUMNS if c not in self.columns]
        if missing:
            raise ValueError(f"trajectory is missing columns: {', '.join(missing)}")
        problem = _shape_problem(self.columns)
        if problem:
            raise ValueError(problem)
        if self.packets and set(self.packets) != set(PACKET_ARRAYS):
            raise ValueError(f"packets must hold {', '.join(PACKET_ARRAYS)}, "
                             f"got {', '.join(sorted(self.packets))}")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __getattr__(self, name: str) -> np.ndarray:
        cols = self.__dict__.get("columns")
        if cols is not None and name in cols:
            return cols[name]
        raise AttributeError(name)

    def __len__(self) -> int:
        return len(self.columns["t"])

    @property
    def joints(self) -> int:
        """The paired joints: 1 for the single-link pair, n for arms with many joints."""
        x = self.columns["x_m"]
        return 1 if x.ndim == 1 else x.shape[1]

    @property
    def dt(self) -> float:
        """The spacing of the logged times (s), from the first two; 0 with fewer than two."""
        t = self.columns["t"]
        return float(t[1] - t[0]) if len(t) > 1 else 0.0

    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` whose bytes depend only on the data (atomic: temp then rename);
        missing parent folders are made, and removed again if the write fails."""
        path = Path(path)
        arrays = {c: np.ascontiguousarray(self.columns[c]) for c in COLUMNS}
        arrays.update({c: np.ascontiguousarray(self.columns[c])
                       for c in (*ARM_COLUMNS, *TASK_COLUMNS) if c in self.columns})
        arrays.update({k: np.ascontiguousarray(self.packets[k]) for k in PACKET_ARRAYS
                       if k in self.packets})
        arrays["scene_toml"] = np.array(self.scene_toml)
        arrays["complete"] = np.array(self.complete)
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
            for name, arr in arrays.items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
                info.external_attr = 0o644 << 16
                data = io.BytesIO()
                np.lib.format.write_array(data, arr, allow_pickle=False)
                zf.writestr(info, data.getvalue())
        made = [p for p in reversed(path.parents) if not p.exists()]
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, buf.getvalue())
        except BaseException:
            for folder in reversed(made):
                with contextlib.suppress(OSError):
                    folder.rmdir()
            raise
        return path

    def to_pandas(self):
        """A ``pandas.DataFrame``: one column per signal, indexed by ``t`` (s).

        ``df.attrs["units"]`` maps each column to its unit, ``df.attrs["complete"]``
        says whether the run finished, ``df.attrs["scene_toml"]`` is the scene.
        Needs the ``[export]`` extra.

        Arms with many joints (per-joint columns (ticks, n)): long format, one row a
        tick and a joint, indexed by the ``MultiIndex`` (``t``, ``joint``), joint
        0 .. n-1.  The per-joint columns (``JOINT_COLUMNS``, ``h_m``, ``h_s``) give joint
        i's value on its row; a column of the tick (``wall_x``, ``contact``, the
        channel's) is repeated on each joint's row, and a Cartesian one (``tip_m``,
        ``tip_s``, ``f_tip_h``, ``f_tip_e``) is three columns ``<name>_x``, ``_y``,
        ``_z``, repeated the same way; so ``df.xs(i, level="joint")`` is joint i's
        table with every column.
        """
        pd = _optional("pandas")
        attrs = {"complete": self.complete, "scene_toml": self.scene_toml}
        if self.columns["x_m"].ndim != 2:
            df = pd.DataFrame({c: self.columns[c] for c in COLUMNS if c != "t"},
                              index=pd.Index(self.columns["t"], name="t"))
            df.attrs.update(units=dict(UNITS), **attrs)
            return df
        ticks, joints = self.columns["x_m"].shape
        index = pd.MultiIndex.from_arrays(
            [np.repeat(self.columns["t"], joints), np.tile(np.arange(joints), ticks)],
            names=["t", "joint"])
        data, units = {}, {"t": UNITS["t"], "joint": "1"}
        for c in self._export_names():
            col = self.columns[c]
            if c in _PER_JOINT:
                data[c], units[c] = col.reshape(-1), UNITS[c]
            elif col.ndim == 2:  # Cartesian
                for a, axis in enumerate(AXES):
                    data[f"{c}_{axis}"] = np.repeat(col[:, a], joints)
                    units[f"{c}_{axis}"] = UNITS[c]
            else:
                data[c], units[c] = np.repeat(col, joints), UNITS[c]
        df = pd.DataFrame(data, index=index)
        df.attrs.update(units=units, **attrs)
        return df

    def to_xarray(self):
        """An ``xarray.Dataset``: one variable per signal on the dimension ``t``.

        Each variable's ``attrs["units"]`` is its unit; the dataset's attrs
        hold ``complete`` and ``scene_toml``.  Needs the ``[export]`` extra.

        Arms with many joints: the per-joint columns (``JOINT_COLUMNS``, ``h_m``, ``h_s``)
        are on (``t``, ``joint``), joint 0 .. n-1, the Cartesian ones (``tip_m``,
        ``tip_s``, ``f_tip_h``, ``f_tip_e``) on (``t``, ``axis``), axis ``x``, ``y``,
        ``z`` (the world frame), the rest on ``t``.
        """
        xr = _optional("xarray")
        t = self.columns["t"]
        coords = {"t": ("t", t, {"units": UNITS["t"]})}
        if self.columns["x_m"].ndim == 2:
            coords["joint"] = ("joint", np.arange(self.columns["x_m"].shape[1]))
            coords["axis"] = ("axis", list(AXES))

        def dims(c: str) -> tuple[str, ...]:
            if self.columns[c].ndim == 1:
                return ("t",)
            return ("t", "joint") if c in _PER_JOINT else ("t", "axis")

        ds = xr.Dataset(
            {c: (dims(c), self.columns[c], {"units": UNITS[c]}) for c in self._export_names()},
            coords=coords,
            attrs={"complete": int(self.complete), "scene_toml": self.scene_toml})
        return ds

    def _export_names(self) -> list[str]:
        """The columns the exports hold, in file order: ``COLUMNS`` but ``t``, then for
        arms with many joints the ``ARM_COLUMNS`` the trajectory has."""
        arms = self.columns["x_m"].ndim == 2
        return [*(c for c in COLUMNS if c != "t"),
                *(c for c in (*ARM_COLUMNS, *TASK_COLUMNS) if arms and c in self.columns)]

    @classmethod
    def load(cls, path: str | Path, joint_shape: tuple[int, ...] | None = None
             ) -> Trajectory:
        """Read a file written by ``save``, checking every column its readers need.

        ``joint_shape``: what the scene that made it pairs, when known (``load_run``
        passes it): ``()`` for the single-link pair (the per-joint columns (ticks,)),
        ``(n,)`` for arms with n joints (the per-joint columns and ``h_m``, ``h_s``
        (ticks, n), the tips and the forces at them (ticks, 3)); None: what ``x_m``
        says.  Arms with many joints must have every ``ARM_COLUMNS`` column.  No column
        may hold NaN or an infinity (a run never writes one), the boolean ones hold
        booleans, and ``t`` increases.

        Raises:
          RunFolderError: naming the file, the column, what it holds and what is
            expected: the file is missing, truncated, not an ``.npz`` of this package,
            or a column is missing, not numeric, of the wrong shape (the scene's
            joints) or not finite; or it has no ticks.
        """
        from mj_teleop.errors import RunFolderError

        path = Path(path)
        with open_npz(path, "trajectory") as z:
            names = set(z.files)
            cols = {c: _read_column(z, c, path)
                    for c in (*COLUMNS, *ARM_COLUMNS, *TASK_COLUMNS) if c in names}
            packets = {k: z[k] for k in PACKET_ARRAYS if k in names}
            scene_toml = str(z["scene_toml"]) if "scene_toml" in names else ""
            complete = bool(z["complete"]) if "complete" in names else True
        _check_columns(path, cols, joint_shape)
        if packets and set(packets) != set(PACKET_ARRAYS):
            raise RunFolderError(f"{path}: the packet arrays are incomplete: it has "
                                 f"{', '.join(sorted(packets))}, expected all of "
                                 f"{', '.join(PACKET_ARRAYS)}")
        for k, arr in packets.items():
            if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
                raise RunFolderError(f"{path}: {k} has dtype {arr.dtype} and shape "
                                     f"{arr.shape}; expected one row of integers")
        for d in _D:
            if packets and len(packets[f"packet_send_{d}"]) != len(packets[f"packet_fate_{d}"]):
                raise RunFolderError(f"{path}: packet_send_{d} and packet_fate_{d} differ "
                                     "in length")
        return cls(columns=cols, scene_toml=scene_toml, complete=complete, packets=packets)


@contextlib.contextmanager
def open_npz(path: str | Path, what: str) -> Iterator[np.lib.npyio.NpzFile]:
    """A run folder's ``.npz`` (``what``: "trajectory", "telemetry"), open to read its
    arrays (never unpickled), closed after the block whatever ``np.load`` made of it.

    Raises:
      RunFolderError: naming the file: not a regular file (a named pipe would hang
        ``np.load``), missing, truncated, an ``.npy`` or not an ``.npz`` at all; an
        array of the block that does not read (an object array: ``ValueError``) too.
    """
    from mj_teleop._text import check_regular_file
    from mj_teleop.errors import RunFolderError, SceneError

    path = Path(path)
    try:
        check_regular_file(path, str(path))
    except SceneError as exc:
        raise RunFolderError(str(exc)) from None
    try:
        # Opened here, so closed whatever np.load makes of it (given the path, a
        # truncated zip was left open: a ResourceWarning on stderr).
        with open(path, "rb") as fh:
            z = np.load(fh, allow_pickle=False)
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise RunFolderError(f"{path}: not a {what} file: it holds one array (an "
                                     ".npy), not the arrays of an .npz written by mj-teleop")
            with z:
                yield z
    except RunFolderError:
        raise
    except FileNotFoundError:
        raise RunFolderError(f"{path}: no such {what} file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise RunFolderError(f"{path}: not a readable {what} file (truncated, or not an .npz "
                             f"written by mj-teleop: {type(exc).__name__})") from None


def _read_column(z: np.lib.npyio.NpzFile, name: str, path: Path) -> np.ndarray:
    """Column ``name`` of the open ``.npz``, never unpickled."""
    from mj_teleop.errors import RunFolderError

    try:
        return z[name]
    except ValueError:  # an object array: never unpickled
        raise RunFolderError(f"{path}: column {name} is not numeric (it holds Python "
                             "objects); expected floating-point numbers") from None


def _check_columns(path: Path, cols: Mapping[str, np.ndarray],
                   joint_shape: tuple[int, ...] | None) -> None:
    """``Trajectory.load``'s checks of the columns read from ``path`` (its docstring)."""
    # Long: one check a column, each with its own message.
    from mj_teleop.errors import RunFolderError

    missing = [c for c in COLUMNS if c not in cols]
    if missing:
        raise RunFolderError(f"{path}: not a complete trajectory: missing column(s) "
                             f"{', '.join(missing)} (a run folder written by an older "
                             "mj-teleop lacks the newer columns: run the scene again)")
    for c, col in cols.items():
        want = np.bool_ if c in BOOL_COLUMNS else np.floating
        wide = (c in JOINT_COLUMNS or c in ARM_COLUMNS
                or (c in TASK_COLUMNS and c not in _TASK_SCALARS))
        if col.ndim not in ((1, 2) if wide else (1,)) or not np.issubdtype(col.dtype, want):
            kind = "booleans" if c in BOOL_COLUMNS else "floating-point numbers"
            if joint_shape is not None:  # the scene's: the very shape
                dims = ", ".join(map(str, _want(c, 0, joint_shape)[1:]))
                rows = f"(ticks, {dims})" if dims else "(ticks,)"
            else:
                rows = "one row or one a joint" if wide else "one row"
            raise RunFolderError(f"{path}: column {c} has dtype {col.dtype} and shape "
                                 f"{col.shape}; expected {rows} of {kind}")
    n = len(cols["t"])
    for c, col in cols.items():
        if len(col) != n:
            raise RunFolderError(f"{path}: column {c} has {len(col)} ticks, t has {n}")
        if c not in BOOL_COLUMNS and not np.all(np.isfinite(col)):
            k = int(np.flatnonzero(~np.isfinite(col).reshape(len(col), -1).all(axis=1))[0])
            raise RunFolderError(f"{path}: column {c} is not finite at tick {k} "
                                 f"({col[k].tolist()!r}); a run never writes non-finite values")
    if not n:
        raise RunFolderError(f"{path}: the trajectory has no ticks")
    if joint_shape is None:
        # the slave's joints (the master's may differ: task space)
        joint_shape = cols["x_s"].shape[1:]
        scene = ""
    else:
        scene = (f" (the scene's arms pair {joint_shape[0]} joints)" if joint_shape
                 else " (the scene's single-link pair)")
    if joint_shape:
        absent = [c for c in ARM_COLUMNS if c not in cols]
        if absent:
            raise RunFolderError(f"{path}: not a complete trajectory of arms with many "
                                 f"joints: missing column(s) {', '.join(absent)} (expected "
                                 f"all of {', '.join(ARM_COLUMNS)}{scene})")
    problem = _shape_problem(cols, joint_shape)
    if problem:
        raise RunFolderError(f"{path}: {problem}{scene}")
    t = cols["t"]
    if n > 1 and not np.all(np.diff(t) > 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise RunFolderError(f"{path}: column t does not increase (t[{k - 1}] = "
                             f"{t[k - 1]!r}, t[{k}] = {t[k]!r})")


def _shape_problem(columns: Mapping[str, np.ndarray],
                   joint_shape: tuple[int, ...] | None = None) -> str | None:
    """Why the columns' shapes do not fit together, or None: every column has t's ticks;
    the per-joint ones are all (ticks,) or all (ticks, n) (``joint_shape``, () or (n,);
    None: what x_m has); the arms' extra columns, when there, are (ticks, 3) or
    (ticks, n)."""
    n = len(columns["t"])
    wide = joint_shape if joint_shape is not None else columns["x_m"].shape[1:]
    widths = Widths.of(columns)
    if widths is not None:  # a task-space run: each side's joints, the axes
        if joint_shape is not None and joint_shape != (widths.s,):
            return (f"column 'x_s' has shape {columns['x_s'].shape}, expected "
                    f"{(n, *joint_shape)}")
        absent = [c for c in TASK_COLUMNS if c not in columns]
        if absent:
            return f"a task-space run's column(s) {', '.join(absent)} are missing"
    for name, col in columns.items():
        want = _want(name, n, wide) if widths is None else _task_want(name, n, widths)
        if col.shape != want:
            return f"column {name!r} has shape {col.shape}, expected {want}"
    return None


def _want(name: str, n: int, wide: tuple[int, ...]) -> tuple[int, ...]:
    """Column ``name``'s shape with ``n`` ticks and per-joint columns ``(n, *wide)``."""
    if name in JOINT_COLUMNS:
        return (n, *wide)
    if name in ("h_m", "h_s"):
        return (n, *(wide or (1,)))
    if name in ARM_COLUMNS:
        return (n, 3)
    return (n,)


def column_shape(name: str, n: int, wide: tuple[int, ...] | Widths) -> tuple[int, ...]:
    """Column ``name``'s shape with ``n`` ticks: ``wide`` the per-joint columns' entries
    (``()``, the single-link pair; ``(n_joints,)``), or a task-space run's ``Widths``."""
    return _task_want(name, n, wide) if isinstance(wide, Widths) else _want(name, n, wide)


def _task_want(name: str, n: int, w: Widths) -> tuple[int, ...]:
    """Column ``name``'s shape in a task-space run of ``n`` ticks (``Widths``)."""
    if name in _MASTER_SIDE:
        return (n, w.m)
    if name in _SLAVE_SIDE:
        return (n, w.s)
    if name in JOINT_COLUMNS or (name in TASK_COLUMNS and name not in _TASK_SCALARS):
        return (n, w.d)  # the packets' columns, the laws' s, the task columns
    if name in ARM_COLUMNS:
        return (n, 3)
    return (n,)


def _optional(module: str):
    """Import an optional dependency of the ``[export]`` extra, or say how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        from mj_teleop.errors import DependencyNotInstalled

        raise DependencyNotInstalled(f"{module} is not installed; it comes with the export "
                                     "extra: pip install 'mj-teleop[export]'") from None
