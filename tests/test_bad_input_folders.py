"""Tampered run folders, for every reader of one (issue 28, class 4).

A run folder is read by ``runfolder.load_run`` alone (``render``, ``plot``, ``compare
--runs``), which checks every column the readers need against the folder's scene: the
joint count, the shapes ((ticks,) for the single-link pair, (ticks, n) for arms with n
joints, the tips (ticks, 3)), numbers, finite, every arm column present.  Each case
here damages a copy of a freshly written folder (a planar2 one and a single-link one,
0.2 s each) and runs each reader on it: exit 2, a message naming the folder's file,
the column and what was expected, no traceback, and the working folder exactly as it
was (``snapshot``: nothing written, the damaged folder untouched).  ``metrics.json``,
read by ``compare --runs``, is checked the same way, and so are the ticks
``serve.replay`` replays.
"""

from __future__ import annotations

import csv
import json
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from test_bad_input import _npz_with, run_cli, snapshot

from mj_teleop.cli import main
from mj_teleop.errors import ArgumentError, RunFolderError
from mj_teleop.runfolder import load_run
from mj_teleop.serve import TELEMETRY, load_ticks, replay

#: 0.2 s at the shipped scenes' dt = 1 ms, every tick logged: the folders' tick count.
TICKS = 200
SHORT = ["-q", "--no-plot", "--set", "sim.duration=0.2"]
RUNS = {
    "planar2": ["planar2_wall", "--set", "human.t_start=0.0"],
    "single": ["contact_wall", "--set", "human.t_start=0.05"],
}


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    """A run folder a scene, written once for the module by the current code."""
    root = tmp_path_factory.mktemp("folders")
    out = {}
    for name, argv in RUNS.items():
        out[name] = root / name
        assert main(["run", *argv, "--out", str(out[name]), *SHORT]) == 0
    return out


def _columns(npz: Path) -> dict[str, np.ndarray]:
    with np.load(npz, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _widen(npz: Path) -> None:
    """Every (ticks, 2) column of a planar2 run given a third joint."""
    _npz_with(npz, **{k: np.concatenate([v, v[:, :1]], axis=1)
                      for k, v in _columns(npz).items() if v.ndim == 2 and v.shape[1] == 2})


def _flatten(npz: Path) -> None:
    """Every per-joint column of a planar2 run made 1-D (joint 0 only)."""
    _npz_with(npz, **{k: v[:, 0].copy() for k, v in _columns(npz).items()
                      if v.ndim == 2 and v.shape[1] == 2})


def _nan(column: str, tick: int) -> Callable[[Path], None]:
    def damage(npz: Path) -> None:
        col = _columns(npz)[column].astype(float)
        col.reshape(len(col), -1)[tick, -1] = np.nan
        _npz_with(npz, **{column: col})
    return damage


def _strings(column: str) -> Callable[[Path], None]:
    def damage(npz: Path) -> None:
        col = _columns(npz)[column]
        _npz_with(npz, **{column: np.full(col.shape, "a")})
    return damage


def _set(**changes) -> Callable[[Path], None]:
    return lambda npz: _npz_with(npz, **changes)


def _truncate(npz: Path) -> None:
    npz.write_bytes(npz.read_bytes()[:2000])


def _npy(npz: Path) -> None:
    with npz.open("wb") as f:
        np.save(f, np.zeros(3))


def _unsorted_t(npz: Path) -> None:
    t = _columns(npz)["t"].copy()
    t[10] = t[9]
    _npz_with(npz, t=t)


#: (folder, damage to its trajectory.npz, what the message must name besides the file)
TAMPERED: dict[str, tuple[str, Callable[[Path], None], list[str]]] = {
    "planar2: no tip_m": ("planar2", _set(tip_m=None),
                          ["missing column(s) tip_m", "tip_m, tip_s, f_tip_h, f_tip_e, h_m, h_s",
                           "2 joints"]),
    "planar2: no h_m": ("planar2", _set(h_m=None), ["missing column(s) h_m", "2 joints"]),
    "planar2: 3 joints": ("planar2", _widen,
                          [f"'x_m' has shape ({TICKS}, 3), expected ({TICKS}, 2)", "2 joints"]),
    "planar2: h_m of 3 joints": (
        "planar2", lambda npz: _npz_with(npz, h_m=np.zeros((TICKS, 3))),
        [f"'h_m' has shape ({TICKS}, 3), expected ({TICKS}, 2)", "2 joints"]),
    "planar2: 1-D columns": ("planar2", _flatten,
                             [f"'x_m' has shape ({TICKS},), expected ({TICKS}, 2)", "2 joints"]),
    "planar2: 1-D tip": ("planar2", lambda npz: _npz_with(npz, tip_m=np.zeros(TICKS)),
                         [f"'tip_m' has shape ({TICKS},), expected ({TICKS}, 3)"]),
    "planar2: NaN in tip_s": ("planar2", _nan("tip_s", 17),
                              ["column tip_s is not finite at tick 17", "nan"]),
    "planar2: NaN in x_s": ("planar2", _nan("x_s", 5), ["column x_s is not finite at tick 5"]),
    "planar2: string column": ("planar2", _strings("f_tip_e"),
                               ["column f_tip_e has dtype <U1",
                                "expected (ticks, 3) of floating-point numbers"]),
    "planar2: integer column": (
        "planar2", lambda npz: _npz_with(npz, u_s=np.zeros((TICKS, 2), dtype=np.int64)),
        ["column u_s has dtype int64", "expected (ticks, 2) of floating-point numbers"]),
    "planar2: truncated": ("planar2", _truncate, ["not a readable trajectory file",
                                                  "truncated"]),
    "planar2: an .npy": ("planar2", _npy, ["not a trajectory file: it holds one array (an .npy)"]),
    "planar2: t not increasing": ("planar2", _unsorted_t, ["column t does not increase",
                                                           "t[9]", "t[10]"]),
    "single: 2-D columns": (
        "single", lambda npz: _npz_with(npz, x_m=np.zeros((TICKS, 2))),
        [f"'x_m' has shape ({TICKS}, 2), expected ({TICKS},)", "single-link pair"]),
    "single: (ticks, 1) columns": (
        "single", lambda npz: _npz_with(npz, **{k: v[:, None] for k, v in
                                                _columns(npz).items() if k in ("x_m", "x_s")}),
        [f"shape ({TICKS}, 1), expected ({TICKS},)", "single-link pair"]),
    "single: no f_e": ("single", _set(f_e=None), ["missing column(s) f_e"]),
    "single: NaN in v_m": ("single", _nan("v_m", 42), ["column v_m is not finite at tick 42"]),
    "single: string column": ("single", _strings("x_s"), ["column x_s has dtype <U1",
                                                          "expected (ticks,) of floating"]),
    "single: truncated": ("single", _truncate, ["not a readable trajectory file"]),
}

#: Each reader of a run folder; {run} the folder, {out} a path beside it to write.
READERS = {
    "render": ["render", "{run}", "--rrd"],  # the cheapest output: no GL, no encoder
    "plot": ["plot", "{run}"],
    "compare --runs": ["compare", "--runs", "{run}", "--out", "{out}"],
}


def _argv(reader: str, run: Path, out: Path) -> list[str]:
    return [a.format(run=run, out=out) for a in READERS[reader]]


def _copy(folders: dict[str, Path], which: str, tmp_path: Path) -> Path:
    run = tmp_path / f"tampered_{which}"
    shutil.copytree(folders[which], run)
    return run


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize("case", TAMPERED)
def test_every_reader_refuses_a_tampered_trajectory_naming_file_column_and_expected(
        case, reader, folders, tmp_path, capsys):
    which, damage, names = TAMPERED[case]
    run = _copy(folders, which, tmp_path)
    damage(run / "trajectory.npz")
    before = snapshot(tmp_path)
    code, message = run_cli(_argv(reader, run, tmp_path / "out"), capsys)
    assert code == 2, message
    assert f"{run / 'trajectory.npz'}:" in message, message
    for name in names:
        assert name in message, (name, message)
    assert "Traceback" not in message and "Warning" not in message, message
    assert len(message.strip().splitlines()) == 1, message
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize("which", RUNS)
def test_every_reader_reads_a_folder_the_current_code_wrote(which, reader, folders, tmp_path,
                                                           capsys):
    # The control of the table above: the same copy, untouched, is read and written from.
    run = _copy(folders, which, tmp_path)
    code, message = run_cli(_argv(reader, run, tmp_path / "out"), capsys)
    assert code == 0, message
    assert "Traceback" not in message
    scene, traj = load_run(run)
    assert len(traj) == TICKS
    assert traj.joints == (2 if which == "planar2" else 1)


# ---------------------------------------------------------------------------
# metrics.json, read by compare --runs
# ---------------------------------------------------------------------------

KEY = "delay_p50_m2s"  # a channel metric compare --runs copies from metrics.json

#: damage to metrics.json's text -> what the message must name besides the file
METRICS: dict[str, tuple[Callable[[str], str], list[str]]] = {
    "truncated": (lambda text: text[:40], ["not valid JSON", "line 2"]),
    "empty": (lambda text: "", ["not valid JSON"]),
    "string-valued": (lambda text: text.replace(f'"{KEY}": 0.1', f'"{KEY}": "0.1"'),
                      [f"{KEY} = '0.1'", "a JSON string", "a number, true, false or null"]),
    "list-valued": (lambda text: text.replace(f'"{KEY}": 0.1', f'"{KEY}": [0.1]'),
                    [f"{KEY} = [0.1]", "a JSON array", "a number, true, false or null"]),
    "object-valued": (lambda text: text.replace(f'"{KEY}": 0.1', f'"{KEY}": {{"a": 1}}'),
                      [f"{KEY} = {{'a': 1}}", "a JSON object"]),
    "NaN": (lambda text: text.replace(f'"{KEY}": 0.1', f'"{KEY}": NaN'),
            [f"{KEY} = NaN", "not finite"]),
    "Infinity": (lambda text: text.replace(f'"{KEY}": 0.1', f'"{KEY}": 1e999'),
                 [f"{KEY} = Infinity", "not finite"]),
    "not an object": (lambda text: "[1, 2]\n", ["holds a JSON array", "an object of metric"]),
    # the text metrics hold text, and the verdict one of its three words
    "verdict not a word": (
        lambda text: re.sub(r'"contact_verdict": [^,]+,', '"contact_verdict": "maybe",', text),
        ["contact_verdict = 'maybe'", "'settles' or 'grows' or 'undetermined', or null"]),
    "why not text": (
        lambda text: re.sub(r'"contact_verdict_why": ("[^"]*"|null),',
                            '"contact_verdict_why": 3,', text),
        ["contact_verdict_why = 3", "a string, or null"]),
}


@pytest.mark.parametrize("which", RUNS)
@pytest.mark.parametrize("case", METRICS)
def test_compare_runs_refuses_a_tampered_metrics_json_and_writes_no_table(
        case, which, folders, tmp_path, capsys):
    damage, names = METRICS[case]
    run = _copy(folders, which, tmp_path)
    path = run / "metrics.json"
    text = path.read_text()
    assert f'"{KEY}": 0.1' in text  # the value the cases edit (T1 = 0.1 s in both scenes)
    path.write_text(damage(text))
    before = snapshot(tmp_path)
    code, message = run_cli(_argv("compare --runs", run, tmp_path / "out"), capsys)
    assert code == 2, message
    assert f"{path}:" in message, message
    for name in names:
        assert name in message, (name, message)
    assert "Traceback" not in message and len(message.strip().splitlines()) == 1, message
    assert snapshot(tmp_path) == before  # no compare.csv: a NaN is never copied into one


@pytest.mark.parametrize("which", RUNS)
def test_compare_runs_copies_metrics_json_and_the_trajectorys_metrics_into_its_row(
        which, folders, tmp_path, capsys):
    from mj_teleop.compare import COLUMNS, RUN_COLUMNS

    run = _copy(folders, which, tmp_path)
    code, message = run_cli(_argv("compare --runs", run, tmp_path / "out"), capsys)
    assert code == 0, message
    with (tmp_path / "out" / "compare.csv").open() as f:
        (row,) = [r for r in csv.DictReader(f) if r["scene"] == run.name]
    saved = json.loads((run / "metrics.json").read_text())
    assert row["kind"] == "smc" and row["status"] == "ok"
    for c in (*COLUMNS, *RUN_COLUMNS):  # written by run, read back by compare: the same
        want = "" if saved[c] is None else str(saved[c])
        assert row[c] == want, c


def test_compare_runs_of_a_folder_without_status_json_reads_it_as_ok(folders, tmp_path,
                                                                     capsys):
    # status.json was read with a bare json.loads: a folder without one was an ENOENT
    run = _copy(folders, "single", tmp_path)
    (run / "status.json").unlink()
    code, message = run_cli(_argv("compare --runs", run, tmp_path / "out"), capsys)
    assert code == 0, message


# ---------------------------------------------------------------------------
# serve.replay: the ticks of a served run
# ---------------------------------------------------------------------------

N = 30  # ticks replayed


def _ticks(joints: int) -> dict[str, np.ndarray]:
    """Ticks as a served slave keeps them (``serve._Ticks``: float arrays): the initial
    packet for 5 ticks, then a new packet each tick, 1 ms old."""
    held = (N, joints) if joints > 1 else (N,)
    seq = np.concatenate([np.full(5, -1.0), np.arange(N - 5, dtype=float)])
    return {"held_seq": seq, "held_x": np.full(held, 0.01), "held_v": np.zeros(held),
            "held_f_hat": np.zeros(held), "held_age": np.full(N, 0.001),
            "fresh": np.ones(N, dtype=bool)}


#: a change to the ticks -> what the message must name (joints: the scene's)
REPLAY: dict[str, tuple[Callable[[dict, int], None], list[str]]] = {
    "held_x missing": (lambda t, j: t.pop("held_x"), ["ticks['held_x']: missing",
                                                      "expected all of held_seq, held_x"]),
    "held_x one joint too many": (
        lambda t, j: t.update(held_x=np.zeros((N, j + 1))),
        ["ticks['held_x']", f"shape ({N}, {{j1}})", "expected numbers of shape"]),
    "held_v one tick short": (lambda t, j: t.update(held_v=t["held_v"][:-1]),
                              ["ticks['held_v']", f"held_seq has {N} ticks"]),
    "held_f_hat strings": (lambda t, j: t.update(held_f_hat=np.full(t["held_f_hat"].shape, "a")),
                           ["ticks['held_f_hat'] has dtype <U1"]),
    "held_age NaN": (lambda t, j: t["held_age"].__setitem__(7, np.nan),
                     ["ticks['held_age'] is not finite at tick 7", "nan"]),
    "held_x inf": (lambda t, j: t["held_x"].__setitem__(3, np.inf),
                   ["ticks['held_x'] is not finite at tick 3"]),
    "held_seq 2-D": (lambda t, j: t.update(held_seq=t["held_seq"][:, None]),
                     ["ticks['held_seq']", f"shape ({N}, 1)", f"shape ({N},)"]),
    "held_seq not whole": (lambda t, j: t["held_seq"].__setitem__(9, 3.5),
                           ["ticks['held_seq'] = 3.5 at tick 9", "whole numbers from -1"]),
    "held_age negative": (lambda t, j: t["held_age"].__setitem__(2, -1.0),
                          ["ticks['held_age'] = -1.0 at tick 2", ">= 0"]),
    "no ticks": (lambda t, j: t.update({k: v[:0] for k, v in t.items()}), ["no ticks"]),
}


@pytest.mark.parametrize("which", RUNS)
@pytest.mark.parametrize("case", REPLAY)
def test_replay_refuses_ticks_of_the_wrong_shape_or_kind_naming_them(case, which, folders):
    scene, _ = load_run(folders[which])
    joints = 2 if which == "planar2" else 1
    ticks = _ticks(joints)
    change, names = REPLAY[case]
    change(ticks, joints)
    with pytest.raises(ArgumentError) as info:
        replay(scene, "slave", ticks)
    message = str(info.value)
    assert message.startswith("serve.replay: ticks"), message
    for name in names:
        assert name.replace("{j1}", str(joints + 1)) in message, (name, message)
    if "shape" in case or "joint" in case:
        assert ("2 joints" if joints == 2 else "single-link pair") in message, message


@pytest.mark.parametrize("which", RUNS)
def test_replay_runs_ticks_of_the_scenes_shape(which, folders):
    # The control of the table above: the same ticks, unchanged, are replayed, every
    # tick holding what it was given.
    scene, _ = load_run(folders[which])
    joints = 2 if which == "planar2" else 1
    run = replay(scene, "slave", _ticks(joints))
    assert len(run.trajectory) == N and not run.stopped
    held = run.ticks["held_x"]
    np.testing.assert_array_equal(held[5:], 0.01)
    assert held.shape == ((N, joints) if joints > 1 else (N,))


def test_replay_refuses_a_list_for_ticks(folders):
    scene, _ = load_run(folders["single"])
    with pytest.raises(ArgumentError, match=r"ticks = list: expected a mapping"):
        replay(scene, "slave", [1, 2])


def test_compare_refuses_a_damaged_run_folder_before_anything_runs(folders, tmp_path, capsys,
                                                                   monkeypatch):
    import importlib

    def no_run(scene):
        raise AssertionError("a run started before the run folders were read")

    # (the package's name `compare` is the function: the module by its full name)
    monkeypatch.setattr(importlib.import_module("mj_teleop.compare"), "run_one", no_run)
    run = _copy(folders, "planar2", tmp_path)
    _npz_with(run / "trajectory.npz", tip_m=None)
    code, message = run_cli(_argv("compare --runs", run, tmp_path / "out"), capsys)
    assert code == 2 and "missing column(s) tip_m" in message, message


def _telemetry(run: Path, ticks: dict[str, np.ndarray], **more) -> Path:
    """A served run's telemetry.npz beside a run folder's files (as ``serve`` writes it)."""
    path = run / TELEMETRY
    arrays = {f"tick_{k}": v for k, v in ticks.items()}
    arrays["timeout"] = np.array(0.25)
    arrays.update(more)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


@pytest.mark.parametrize("which", RUNS)
def test_load_ticks_reads_a_served_folders_ticks_for_replay(which, folders, tmp_path):
    run = _copy(folders, which, tmp_path)
    want = _ticks(2 if which == "planar2" else 1)
    _telemetry(run, want)
    ticks, timeout = load_ticks(run)
    assert timeout == 0.25 and set(ticks) == set(want)
    for k, v in want.items():
        np.testing.assert_array_equal(ticks[k], v, err_msg=k)
    scene, _ = load_run(run)
    assert len(replay(scene, "slave", ticks, timeout=timeout).trajectory) == N


#: damage to a telemetry.npz -> what the message must name besides the file
TELEMETRY_CASES: dict[str, tuple[Callable[[Path, dict, int], None], list[str]]] = {
    "truncated": (lambda run, t, j: _truncate(_telemetry(run, t)),
                  ["not a readable telemetry file", "truncated"]),
    "held_x of one joint more": (
        lambda run, t, j: _telemetry(run, {**t, "held_x": np.zeros((N, j + 1))}),
        ["tick_held_x has dtype float64 and shape", "expected numbers of shape"]),
    "held_v missing": (lambda run, t, j: _telemetry(run, {**t, "held_v": None}),
                       ["tick_held_v: missing"]),
    "held_age NaN": (lambda run, t, j: _telemetry(run, {**t, "held_age": np.full(N, np.nan)}),
                     ["tick_held_age is not finite at tick 0"]),
    "held_f_hat objects": (
        lambda run, t, j: _telemetry(run, {**t, "held_f_hat": np.array([None] * N)}),
        ["not a readable telemetry file"]),
    "no timeout": (lambda run, t, j: _telemetry(run, t, timeout=None),
                   ["timeout = none", "seconds > 0"]),
    "timeout NaN": (lambda run, t, j: _telemetry(run, t, timeout=np.array(np.nan)),
                    ["timeout = nan", "seconds > 0"]),
    "timeout a string": (lambda run, t, j: _telemetry(run, t, timeout=np.array("0.25")),
                         ["timeout = '0.25'", "seconds > 0"]),
}


@pytest.mark.parametrize("which", RUNS)
@pytest.mark.parametrize("case", TELEMETRY_CASES)
def test_load_ticks_refuses_a_tampered_telemetry_npz_naming_file_and_array(
        case, which, folders, tmp_path):
    run = _copy(folders, which, tmp_path)
    joints = 2 if which == "planar2" else 1
    damage, names = TELEMETRY_CASES[case]
    damage(run, _ticks(joints), joints)
    before = snapshot(tmp_path)
    with pytest.raises(RunFolderError) as info:
        load_ticks(run)
    message = str(info.value)
    assert message.startswith(f"{run / TELEMETRY}:"), message
    for name in names:
        assert name in message, (name, message)
    assert snapshot(tmp_path) == before
