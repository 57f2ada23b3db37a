"""Architectures side by side: each kind on each scene, the metrics, one figure a scene.

``compare(scenes, kinds)`` runs every (scene, kind) pair with the kind's
default keys (and the caller's overrides, applied to every pair) and returns
a ``Comparison``: its rows (``COLUMNS``, from ``metrics.compute``), the
trajectories, ``.markdown()``, ``.to_csv()``, ``.figure(scene)`` and
``.save(folder)``.  A kind is any registered one: built in, an installed
entry point (``mj_teleop.controllers``) or ``register``'d, optionally with
its own keys, ``NAME(key=value, ...)``: ``tdpa(base=smc, mode=bound)`` is
the paper's controller under the exact passivity layer, a column of its own
(``parse_kinds``).

The table's columns (``metrics.py`` defines each)::

    pos_err_rms_free          free-motion position tracking, rms(x_m - x_s) (rad)
    force_reflection_err_rms  contact force tracking, rms(f_h - f_e) in contact (N·m)
    pos_err_rms_contact       position error in contact, rms(x_m - x_s) (rad)
    f_e_peak                  peak contact torque (N·m)
    contact_settles           the contact oscillation decays (true), grows (false); null where
                              the fit cannot tell or the slave is not in contact at the end
    contact_verdict           the same as text: settles, grows, undetermined (- out of contact)
    contact_growth_rate       its fitted growth rate (1/s)
    contact_growth_rate_err   the rate's standard error (1/s)
    channel_energy_generated  the most energy the channel gave out beyond what it took (J)
    f_e_est_err_rms           the environment observer's error, rms(f_e - f̂_e) (N·m)

A run that diverges is a row with ``status = "diverged"`` and its metrics over
the ticks before the divergence.

A scene of arms with many joints (``arms.model``) runs each kind on every joint;
its columns are the same metrics over the norm across the joints (``metrics.py``,
"Arms with many joints"), and its figure draws a line a joint.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop import metrics
from mj_teleop.scene import Scene, load_scene
from mj_teleop.trajectory import Trajectory

#: The metrics the table reports, in order (module docstring).
COLUMNS: tuple[str, ...] = (
    "pos_err_rms_free", "force_reflection_err_rms", "pos_err_rms_contact", "f_e_peak",
    "contact_settles", "contact_verdict", "contact_growth_rate", "contact_growth_rate_err",
    "channel_energy_generated", "f_e_est_err_rms",
)
#: The channel's columns added when run folders are set beside the runs (``runs``): a
#: served run's telemetry (``mj-teleop serve``) has the modelled channel's names.
RUN_COLUMNS: tuple[str, ...] = (
    "delay_p50_m2s", "delay_p99_m2s", "received_fraction_m2s", "delay_p50_s2m",
    "delay_p99_s2m", "received_fraction_s2m",
)
#: The kinds ``mj-teleop compare`` runs when ``--kinds`` is not given.
DEFAULT_KINDS: tuple[str, ...] = ("smc", "pd", "four_channel", "wave", "tdpa")


def parse_kinds(text: str | Sequence[str]) -> list[tuple[str, str, tuple[str, ...]]]:
    """``"smc,tdpa(base=smc, mode=bound)"`` -> [(label, kind, overrides)].

    Items are separated by commas outside parentheses; an item is a kind name,
    optionally followed by ``(key=value, ...)``: ``[controller]`` keys of that
    column (applied after the caller's overrides).  The label is the item
    without spaces.  A sequence of items is parsed item by item.

    >>> parse_kinds("smc,tdpa(base=smc, mode=bound)")  # doctest: +NORMALIZE_WHITESPACE
    [('smc', 'smc', ()),
     ('tdpa(base=smc,mode=bound)', 'tdpa', ('controller.base=smc', 'controller.mode=bound'))]

    Raises:
      SceneError: an empty item, unbalanced parentheses or a key without ``=``.
    """
    from mj_teleop.errors import SceneError

    items: list[str] = []
    if isinstance(text, str):
        depth, cur = 0, ""
        for ch in text:
            if ch == "," and depth == 0:
                items.append(cur)
                cur = ""
                continue
            depth += {"(": 1, ")": -1}.get(ch, 0)
            if depth < 0:
                raise SceneError(f"--kinds {text!r}: a ')' without its '('")
            cur += ch
        if depth:
            raise SceneError(f"--kinds {text!r}: a '(' without its ')'")
        items.append(cur)
    else:
        items = list(text)
    out = []
    for raw in items:
        item = "".join(raw.split())
        if not item:
            raise SceneError(f"--kinds {text!r}: an empty item; give kind names, e.g. "
                             f"{','.join(DEFAULT_KINDS)}")
        name, _, rest = item.partition("(")
        keys: tuple[str, ...] = ()
        if rest:
            if not rest.endswith(")") or not name:
                raise SceneError(f"--kinds item {raw.strip()!r}: write NAME(key=value, ...)")
            pairs = [p for p in rest[:-1].split(",") if p]
            bad = [p for p in pairs if "=" not in p or p.startswith("=")]
            if bad:
                raise SceneError(f"--kinds item {raw.strip()!r}: {bad[0]!r} is not key=value")
            if any(p.partition("=")[0] == "kind" for p in pairs):
                raise SceneError(f"--kinds item {raw.strip()!r}: the column's kind is its name "
                                 f"({name!r}); kind= cannot change it (write the kind itself "
                                 "as its own item)")
            keys = tuple(f"controller.{p}" for p in pairs)
        out.append((item, name, keys))
    return out


def run_one(scene: Scene) -> tuple[Trajectory, str]:
    """One run: (trajectory, "ok"), or the kept part and "diverged: <message>"."""
    from mj_teleop.simulate import run_or_diverged

    traj, exc = run_or_diverged(scene)
    return traj, "ok" if exc is None else f"diverged: {exc}"


@dataclass(frozen=True)
class Comparison:
    """The rows of a comparison (one per scene and kind) and their trajectories."""

    scenes: tuple[Scene, ...]
    kinds: tuple[str, ...]
    rows: tuple[dict[str, Any], ...]
    trajectories: dict[tuple[str, str], Trajectory] = field(repr=False)
    #: each scene's label in the rows (its name, made unique where two scenes share one)
    labels: tuple[str, ...] = ()
    #: the table's metric columns (``COLUMNS``, and ``RUN_COLUMNS`` with run folders)
    columns: tuple[str, ...] = COLUMNS

    def markdown(self) -> str:
        """One table, a line per (scene, kind)."""
        head = ["scene", "kind", "status", *self.columns]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in self.rows:
            status = r["status"] if r["status"] in ("ok", "interrupted") else "diverged"
            lines.append("| " + " | ".join([r["scene"], r["kind"], status,
                                            *(_fmt(r.get(c)) for c in self.columns)]) + " |")
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        """The rows as CSV text, a header then a line per (scene, kind); a missing value empty."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["scene", "kind", "status", *self.columns])
        for r in self.rows:
            w.writerow([r["scene"], r["kind"], r["status"],
                        *("" if r.get(c) is None else r[c] for c in self.columns)])
        return buf.getvalue()

    def figure(self, scene_name: str, fig: Any = None) -> Any:
        """The kinds side by side on one scene: positions, torques, channel energy.

        On arms with many joints a colour a joint and a line style a signal (x_m solid,
        x_s dashed; f_h, f_e likewise), with one legend for the figure below the panels
        (issue 30: a legend an axes, 28 entries on OpenArm, covered a panel)."""
        from matplotlib.figure import Figure

        from mj_teleop.plot import CONTACT_RGBA, contact_spans, decimate_minmax

        kinds = self.kinds
        task = any("y_m" in tr.columns for (name, _), tr in self.trajectories.items()
                   if name == scene_name)  # task space: the tools, a line an axis
        joints = max((_compared(tr)[0]["x_s"].shape[1] if task else tr["x_m"].shape[1]
                      for (name, _), tr in self.trajectories.items()
                      if name == scene_name and tr["x_m"].ndim == 2), default=0)
        if fig is None:
            fig = Figure(figsize=(3.2 * len(kinds), 6.4 + (0.6 if joints else 0.0)), dpi=100)
        fig.clear()
        axes = fig.subplots(3, len(kinds), sharex=True, squeeze=False)
        panels = (("m" if task else "rad", (("x_m", "y_m" if task else "x_m"),
                                            ("x_s", "p_s" if task else "x_s"))),
                  ("N" if task else "N·m", (("f_h", "F_h" if task else "f_h"),
                                            ("f_e", "κ F_e" if task else "f_e"))),
                  ("J", (("energy", "channel energy"),)))
        colours = _joint_colours(joints)
        for j, kind in enumerate(kinds):
            traj = self.trajectories[(scene_name, kind)]
            t = traj["t"]
            cols, _ = _compared(traj)
            cols["energy"] = metrics.channel_energy(traj)
            spans = contact_spans(t, traj["contact"]) if len(t) else []
            for i, (unit, lines) in enumerate(panels):
                ax = axes[i, j]
                for a, b in spans:
                    ax.axvspan(a, b, color=CONTACT_RGBA, lw=0)
                for n_line, (col, label) in enumerate(lines):
                    for q, (y, text) in enumerate(_joint_lines(cols[col], label)):
                        td, yd = decimate_minmax(t, y, 400)
                        style = ({} if not joints else
                                 {"color": "0.2" if col == "energy" else colours[q],
                                  "ls": "--" if n_line else "-"})
                        ax.plot(td, yd, lw=0.9, label=text, **style)
                ax.grid(True, lw=0.4, alpha=0.5)
                ax.tick_params(labelsize=7)
                if j == 0:
                    ax.set_ylabel(unit, fontsize=8)
                if i == 0:
                    row = next(r for r in self.rows
                               if r["scene"] == scene_name and r["kind"] == kind)
                    ax.set_title(kind + ("" if row["status"] == "ok" else " (diverged)"),
                                 fontsize=9)
                if j == len(kinds) - 1 and not joints:
                    ax.legend(fontsize=6, loc="upper right", frameon=False)
            axes[-1, j].set_xlabel("t (s)", fontsize=8)
        bottom = 0.08
        if joints:
            names = (_compared(next(tr for (name, _), tr in self.trajectories.items()
                                    if name == scene_name))[1] if task
                     else [f"j{q}" for q in range(joints)])
            bottom = _entries_legend(fig, colours, names, task)
        fig.suptitle(f"{scene_name}: kinds side by side (shaded: in contact)", fontsize=10)
        fig.subplots_adjust(left=0.06, right=0.99, bottom=bottom, top=0.9, wspace=0.3,
                            hspace=0.2)
        return fig

    def save(self, folder: str | Path) -> list[Path]:
        """compare.md, compare.csv and compare_<scene>.png in ``folder`` (written atomically)."""
        from mj_teleop.files import atomic_write_bytes, file_part, png_bytes

        folder = Path(folder)
        written = []
        for name, data in (("compare.md", self.markdown().encode()),
                           ("compare.csv", self.to_csv().encode())):
            atomic_write_bytes(folder / name, data)
            written.append(folder / name)
        for label in self.labels or tuple(sc.name for sc in self.scenes):
            if not any(key[0] == label for key in self.trajectories):
                continue  # run folders only: the table, no figure
            path = folder / f"compare_{file_part(label)}.png"
            atomic_write_bytes(path, png_bytes(self.figure(label)))
            written.append(path)
        return written


def _entries_legend(fig: Any, colours: list[Any], names: list[str], task: bool) -> float:
    """The figure's one legend below its panels: a colour an entry (``names``: the joints,
    or a task-space run's axes) and a line style a signal; returns the panels' bottom."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colours[q], lw=1.5, label=label)
               for q, label in enumerate(names)]
    pair = ("y_m, F_h", "p_s, κ F_e") if task else ("x_m, f_h", "x_s, f_e")
    handles += [Line2D([], [], color="0.2", lw=0.9, ls="-", label=pair[0]),
                Line2D([], [], color="0.2", lw=0.9, ls="--", label=pair[1])]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 9),
               fontsize=7, frameon=False)
    return 0.08 + 0.05 * -(-len(handles) // 9)


def _compared(traj: Any) -> tuple[dict[str, Any], list[str]]:
    """The figure's columns of a run, ``x_m``, ``x_s``, ``f_h``, ``f_e``, and the names of
    their entries: the joints', or for a task-space run (issue 32) the tools' along the
    axes (the master's in the slave's coordinates and the slave's, from the slave tool's
    start, m; the operator's force and the force scale times the wall's, N)."""
    if "y_m" not in traj.columns:
        n = traj["x_m"].shape[1] if traj["x_m"].ndim == 2 else 0
        return {c: traj[c] for c in ("x_m", "x_s", "f_h", "f_e")}, [f"j{q}" for q in range(n)]
    idx, kappa = metrics.task_scene(traj) or (list(range(traj["p_s"].shape[1])), 1.0)
    start = traj["p_s"][:1]
    return ({"x_m": traj["y_m"] - start, "x_s": traj["p_s"] - start,
             "f_h": traj["f_tip_h"][:, idx], "f_e": kappa * traj["f_tip_e"][:, idx]},
            ["xyz"[i] for i in idx])


def _joint_colours(n: int) -> list[Any]:
    """A colour a joint: matplotlib's tab10 up to 10 joints, else n from its turbo map."""
    if n == 0:
        return []
    import matplotlib

    if n <= 10:
        return [matplotlib.colormaps["tab10"](q) for q in range(n)]
    return [matplotlib.colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, n)]


def _joint_lines(y: Any, label: str) -> list[tuple[Any, str]]:
    """A column as the figure's lines: itself, or for arms with many joints one line a
    joint, labelled ``<label> j<i>``."""
    if y.ndim == 1:
        return [(y, label)]
    return [(y[:, i], f"{label} j{i}") for i in range(y.shape[1])]


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    return f"{v:.3g}"


def compare(scenes: Sequence[str | Path | Scene], kinds: Sequence[str] = DEFAULT_KINDS,
            overrides: Sequence[str] = (), executor: Executor | None = None,
            runs: Sequence[str | Path] = ()) -> Comparison:
    """Run each kind on each scene (its defaults, plus ``overrides``) and tabulate.

    Args:
      scenes: scene files, shipped scene names, or ``Scene`` objects (none, with runs).
      runs: run folders to set beside them, one row each (a served run, ``mj-teleop
        serve``, or a simulated one): its metrics from its trajectory, as the runs', and
        the channel's (``RUN_COLUMNS``) from its ``metrics.json`` (a served run's are its
        telemetry's, under the modelled channel's names); the table only, no figure.
      kinds: controller kinds (each must be registered), each optionally with its
        keys: ``"smc,tdpa(base=smc)"`` or a sequence of such items (``parse_kinds``).
      overrides: ``SECTION.KEY=VALUE`` strings applied to every run (before the kind).
      executor: optional ``concurrent.futures.Executor`` for the runs (default: in turn).

    Raises:
      SceneError: a scene, an override or a kind that does not load (names it).
    """
    from mj_teleop.errors import ArgumentError, SceneError

    if isinstance(scenes, (str, Path, Scene)) or not isinstance(scenes, Sequence):
        raise ArgumentError(f"compare: scenes = {scenes!r}: expected a list of scene files, "
                            "shipped scene names or Scene objects")
    if not scenes and not runs:
        raise SceneError("compare: scenes = []: give at least one scene (or run folder)")
    if isinstance(overrides, str):
        raise ArgumentError(f"compare: overrides = {overrides!r}: expected a list of "
                            "'section.key=value' strings")
    if executor is not None and not callable(getattr(executor, "map", None)):
        raise ArgumentError(f"compare: executor = {executor!r}: expected a "
                            "concurrent.futures.Executor (an object with map)")
    columns = parse_kinds(kinds)
    kinds = [label for label, _, _ in columns]
    from mj_teleop.controllers import specs

    known = specs()
    unknown = [name for _, name, _ in columns if name not in known]
    if unknown:
        raise SceneError("compare: unknown kind(s) " + ", ".join(map(repr, unknown))
                         + f"; kinds: {', '.join(known)}")
    if len(set(kinds)) != len(kinds):
        raise SceneError(f"compare: kinds = {kinds}: a column is listed twice")
    loaded: list[Scene] = []
    jobs: list[tuple[Scene, str, Scene]] = []
    for sc in scenes:
        if not isinstance(sc, (str, Path, Scene)):
            raise ArgumentError(f"compare: scene {sc!r}: expected a scene file, a shipped "
                                "scene name or a Scene")
        base = sc if isinstance(sc, Scene) else load_scene(sc, list(overrides))
        loaded.append(base)
        for label, kind, keys in columns:
            if isinstance(sc, Scene):
                ksc = base.replace(controller=_with_kind(base, kind))
                ksc = ksc.with_overrides(keys) if keys else ksc
            else:
                ksc = load_scene(sc, [*overrides, f"controller.kind={kind}", *keys])
            jobs.append((base, label, ksc))
    # The run folders are read (and a damaged one refused) before anything runs.
    run_rows = [_run_row(Path(r)) for r in runs]
    if executor is None:
        results = [run_one(ksc) for _, _, ksc in jobs]
    else:
        results = list(executor.map(run_one, [ksc for _, _, ksc in jobs]))
    labels = _scene_labels(loaded)
    rows, trajs = [], {}
    for (sc, kind, _), (traj, status) in zip(jobs, results, strict=True):
        m = metrics.compute(traj)
        label = labels[id(sc)]
        rows.append({"scene": label, "kind": kind, "status": status,
                     **{c: m[c] for c in COLUMNS}})
        trajs[(label, kind)] = traj
    columns = _add_runs(rows, trajs, run_rows) if runs else COLUMNS
    return Comparison(scenes=tuple(loaded), kinds=tuple(kinds), rows=tuple(rows),
                      trajectories=trajs, labels=tuple(labels[id(s)] for s in loaded),
                      columns=columns)


def _add_runs(rows: list[dict[str, Any]], trajs: dict, run_rows: Sequence[dict[str, Any]]
              ) -> tuple[str, ...]:
    """The run folders' rows (``_run_row``) after the runs', the runs' channel metrics
    added to theirs (``RUN_COLUMNS``); returns the table's columns."""
    for r in rows:
        m = metrics.compute(trajs[(r["scene"], r["kind"])])
        r.update({c: m.get(c) for c in RUN_COLUMNS})
    rows += run_rows
    return (*COLUMNS, *RUN_COLUMNS)


def _run_row(folder: Path) -> dict[str, Any]:
    """A run folder's row: its folder's name, its kind ("<kind> (served <side>)" for a
    served run), its status, the metrics from its trajectory and the channel's from its
    ``metrics.json`` (``RunFolderError`` naming the folder, the file, the column or key,
    when it is not a run folder: ``runfolder.load_run``, ``read_status``,
    ``read_metrics``)."""
    from mj_teleop import runfolder
    from mj_teleop.errors import RunFolderError

    scene, traj = runfolder.load_run(folder)
    status = runfolder.read_status(folder)
    if not isinstance(status.get("status", "ok"), str):
        raise RunFolderError(f"{folder / runfolder.STATUS}: status = {status['status']!r}; "
                             "expected a string (ok, diverged, interrupted)")
    saved = runfolder.read_metrics(folder)
    m = metrics.compute(traj)
    kind = scene.controller.kind
    if status.get("command") == "serve":
        kind += f" (served {'slave' if 'packets_m2s' in saved else 'master'})"
    row = {"scene": folder.name, "kind": kind, "status": status.get("status", "ok"),
           **{c: m[c] for c in COLUMNS}}
    row.update({c: saved.get(c) for c in RUN_COLUMNS})
    return row


def _scene_labels(scenes: Sequence[Scene]) -> dict[int, str]:
    """Each scene's label in the table and its figure's name: its name, or, where two
    scenes share a name (``a/contact_wall.toml``, ``b/contact_wall.toml``), the name with
    its file's folder, then a count."""
    counts: dict[str, int] = {}
    for s in scenes:
        counts[s.name] = counts.get(s.name, 0) + 1
    out: dict[int, str] = {}
    used: set[str] = set()
    for s in scenes:
        label = s.name
        if counts[s.name] > 1 and s.path is not None:
            label = f"{Path(s.path).parent.name}-{s.name}"
        base, n = label, 2
        while label in used:
            label, n = f"{base}-{n}", n + 1
        used.add(label)
        out[id(s)] = label
    return out


def _with_kind(scene: Scene, kind: str):
    """The scene's controller section with ``kind`` and that kind's default keys."""
    import dataclasses

    from mj_teleop.controllers import get_spec

    spec = get_spec(kind)
    options = spec.config() if spec.config is not None else None
    return dataclasses.replace(scene.controller, kind=kind, options=options)


__all__ = ["COLUMNS", "DEFAULT_KINDS", "Comparison", "compare", "parse_kinds", "run_one"]
