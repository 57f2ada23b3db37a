"""Sweeps: the grid, the executors, the table, resume; against separate ``mj-teleop run`` calls."""

from __future__ import annotations

import concurrent.futures as cf
import csv
import hashlib
import io
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_names_its_build

import mj_teleop
from mj_teleop import runfolder
from mj_teleop.cli import main
from mj_teleop.cli.sweep import parse_axes
from mj_teleop.errors import DependencyNotInstalled, SceneError
from mj_teleop.progress import ProgressBar
from mj_teleop.sweep import (
    Axis,
    InProcessExecutor,
    axes_from_grid,
    expand,
    load_sweep_toml,
    parse_spec,
    sweep,
)
from mj_teleop.versions import describe

BASE = ["sim.duration=2.0"]
# A 3 x 3 grid: the delay (both ways) against theta (both sides).
T_VALUES = (0.05, 0.1, 0.2)
THETA_VALUES = (0.0, 0.3, 0.6)
GRID = ["--grid", "channel.T1,channel.T2=0.05,0.1,0.2",
        "--grid", "controller.theta_m,controller.theta_s=0:0.6:3"]
NOMINAL = ["controller.nominal.m_m=0.0018", "controller.nominal.c_m=0.002",
           "controller.nominal.m_s=0.0018", "controller.nominal.c_s=0.002"]


def _read_csv(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(path.read_text(encoding="utf-8"))))


def _without(rows, *cols):
    return [{k: v for k, v in r.items() if k not in cols} for r in rows]


@pytest.fixture(scope="module")
def separate_runs(tmp_path_factory):
    """The nine points as nine ``mj-teleop run`` calls: (metrics.json, run folder) per point."""
    root = tmp_path_factory.mktemp("separate")
    ref = {}
    for T in T_VALUES:
        for th in THETA_VALUES:
            out = root / f"T{T}_th{th}"
            sets = [*BASE, f"channel.T1={T}", f"channel.T2={T}", f"controller.theta_m={th}",
                    f"controller.theta_s={th}"]
            argv = ["run", "contact_wall", "-q", "--out", str(out)]
            for s in sets:
                argv += ["--set", s]
            assert main(argv) == 0
            ref[(T, th)] = out
    return ref


@pytest.fixture(scope="module")
def dask_cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        yield cluster


def _check_against_separate_runs(out: Path, separate_runs, keep_runs: bool) -> None:
    rows = _read_csv(out / "sweep.csv")
    assert [int(r["point"]) for r in rows] == list(range(9))  # grid order, not completion
    for r, (T, th) in zip(rows, [(T, th) for T in T_VALUES for th in THETA_VALUES],
                          strict=True):
        assert float(r["channel.T1"]) == float(r["channel.T2"]) == T
        assert float(r["controller.theta_m"]) == float(r["controller.theta_s"]) == th
        run = separate_runs[(T, th)]
        want = json.loads((run / "metrics.json").read_text())
        assert r["status"] == "ok"
        for k, v in want.items():  # every metric, bit for bit (repr round-trips a float)
            got = r[k]
            if v is None:
                assert got == "", k
            elif isinstance(v, (bool, str)):  # contact_settles; contact_verdict(_why)
                assert got == str(v), k
            else:
                assert float(got) == v, k
        # The hash is that of the scene the separate run wrote.
        assert r["hash"] == hashlib.sha256((run / "scene.toml").read_bytes()).hexdigest()
        if keep_runs:
            folder = out / "runs" / r["hash"]
            for name in ("trajectory.npz", "metrics.json", "scene.toml"):
                assert (folder / name).read_bytes() == (run / name).read_bytes(), name


@pytest.mark.slow
@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_3x3_grid_matches_nine_separate_runs(jobs, separate_runs, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "sw"
    argv = ["sweep", "contact_wall", *GRID, "--jobs", jobs, "--out", str(out), "-q"]
    for s in BASE:
        argv += ["--set", s]
    if jobs == "2":
        argv.append("--keep-runs")
    assert main(argv) == 0
    _check_against_separate_runs(out, separate_runs, keep_runs=jobs == "2")
    assert (out / "sweep.parquet").exists() and (out / "sweep.toml").exists()


@pytest.mark.slow
def test_a_3x3_grid_on_a_dask_cluster_matches_nine_separate_runs(dask_cluster, separate_runs,
                                                                   tmp_path, capsys):
    out = tmp_path / "sw"
    addr = dask_cluster.scheduler_address  # tcp://127.0.0.1:PORT
    assert addr.startswith("tcp://127.0.0.1:")
    argv = ["sweep", "contact_wall", *GRID, "--executor", "dask://" + addr[len("tcp://"):],
            "--out", str(out), "-q", "--set", BASE[0]]
    assert main(argv) == 0
    assert f"on dask {addr}" in capsys.readouterr().out
    _check_against_separate_runs(out, separate_runs, keep_runs=False)


@pytest.mark.slow
def test_the_api_returns_the_table_and_exports(dask_cluster, tmp_path):
    distributed = pytest.importorskip("distributed")
    scene = mj_teleop.load_scene("contact_wall", BASE)
    grid = {"channel.T1": [0.05, 0.2], "controller.kind": "smc,pd"}
    with distributed.Client(dask_cluster) as client:
        res = mj_teleop.sweep(scene, grid, executor=client.get_executor(pure=False))
    local = mj_teleop.sweep(scene, grid)  # in-process
    df = res.table
    assert list(df["controller.kind"]) == ["smc", "pd", "smc", "pd"]
    assert df.drop(columns="wall_time").equals(local.table.drop(columns="wall_time"))
    assert df["pos_err_rms_free"].dtype == float and df["point"].dtype == np.int64
    ds = res.to_xarray()
    assert dict(ds.sizes) == {"channel.T1": 2, "controller.kind": 2}
    assert ds["f_e_peak"].sel({"channel.T1": 0.2, "controller.kind": "pd"}).item() == \
        df["f_e_peak"][3]
    fig = res.plot(x="channel.T1", y="f_e_peak", hue="controller.kind",
                   path=tmp_path / "p.png")
    from matplotlib.figure import Figure

    assert isinstance(fig, Figure) and len(fig.axes[0].lines) == 2
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="controller.kind"):
        res.plot(x="channel.T1", y="f_e_peak")  # the other axis has two values


@pytest.mark.slow
def test_a_diverging_point_is_a_row_and_keeps_its_partial_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT on a bad acceleration
    # An observer that believes m̂_m = 1 kg·m² (555 x the arm) diverges (test_cli.py).
    sets = ["sim.duration=1.0", *NOMINAL]
    scene = mj_teleop.load_scene("contact_wall", [*sets, "controller.nominal.m_m=1.0"])
    with pytest.raises(mj_teleop.DivergenceError) as info:
        mj_teleop.run(scene)
    out = tmp_path / "sw"
    argv = ["sweep", "--grid", "controller.nominal.m_m=0.0018,1.0", "--jobs", "1",
            "--keep-runs", "--out", str(out), "-q"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    ok, bad = _read_csv(out / "sweep.csv")
    assert ok["status"] == "ok" and ok["f_e_peak"] != ""
    assert bad["status"] == "diverged" and float(bad["diverged_at"]) == info.value.time
    assert "diverged" in bad["error"] and bad["f_e_peak"] == "" and bad["wall_time"] != ""
    folder = out / "runs" / bad["hash"]
    assert json.loads((folder / "status.json").read_text())["status"] == "diverged"
    assert not (folder / "metrics.json").exists()
    traj = mj_teleop.Trajectory.load(folder / "trajectory.npz")
    assert not traj.complete and len(traj) == len(info.value.trajectory)
    assert mj_teleop.load_scene(folder / "scene.toml") == scene
    # A kept run is a run folder like any other: render reads it.
    assert main(["render", str(folder), "--rrd", str(tmp_path / "bad.rrd")]) == 0
    assert (tmp_path / "bad.rrd").stat().st_size > 0


@pytest.mark.parametrize(("grid", "match"), [
    (["--grid", "channel.T1=0.1,0.1005"], r"channel\.T1 = 0\.1005.*whole number of sim\.dt"),
    (["--grid", "channel.T3=0.1,0.2"], r"channel\.T3.*did you mean 'channel\.T[12]'"),
    (["--grid", "controller.kind=smc,lqr"], r"controller\.kind = 'lqr'.*smc, pd"),
    (["--grid", "controller.theta_m=0:1:3"], r"controller\.theta_m = 1\.0.*\[0, 1\)"),
    (["--grid", "channel.T1=0:0.2:x"], r"count = 'x'"),
    (["--grid", "wall.stiffness=0:100:3:log"], r"log spec needs start, stop > 0"),
    (["--zip", "channel.T1=0.1,0.2", "--zip", "channel.T2=0.1"], r"--zip.*same number"),
    (["--grid", "channel.T1"], r"expected KEY=SPEC"),
    (["--grid", "channel.T1=0.1", "--executor", "slurm://x"], r"--executor 'slurm://x'"),
])
def test_bad_input_exits_2_before_anything_runs_or_is_written(grid, match, tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["sweep", *grid, "--out", str(out), "-q", "--set", "sim.duration=1.0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mj-teleop: error:")
    import re

    assert re.search(match, err), err
    assert not out.exists()


def test_a_bad_point_deep_in_the_grid_is_refused_up_front(tmp_path):
    # Point 4 of 6 is bad (T1 is the outer axis); the executor must never be called.
    class Refuse(cf.Executor):
        def submit(self, *a, **k):
            raise AssertionError("ran a point before validating the grid")

    scene = mj_teleop.load_scene("contact_wall", ["sim.duration=1.0"])
    with pytest.raises(SceneError, match=r"point 4 .*channel\.T1=0\.2505"):
        sweep(scene, {"channel.T1": [0.1, 0.2, 0.2505], "controller.kind": ["smc", "pd"]},
              executor=Refuse(), out=tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_the_dask_path_names_the_extra_when_distributed_is_missing(tmp_path, capsys,
                                                                    monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    out = tmp_path / "never"
    assert main(["sweep", "--grid", "channel.T1=0.1", "--executor", "dask://127.0.0.1:1",
                 "--out", str(out), "-q"]) == 2
    assert "pip install 'mj-teleop[sweep]'" in capsys.readouterr().err
    assert not out.exists()
    with pytest.raises(DependencyNotInstalled, match=r"mj-teleop\[sweep\]"):
        from mj_teleop.sweep import open_executor

        with open_executor(2, "dask-local"):
            pass


def test_without_pandas_the_local_sweep_still_writes_csv(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    scene = mj_teleop.load_scene("contact_wall", ["sim.duration=1.0"])
    res = sweep(scene, {"channel.T1": [0.1]}, out=tmp_path)
    assert (tmp_path / "sweep.csv").exists() and not (tmp_path / "sweep.parquet").exists()
    assert res.rows[0]["status"] == "ok"
    with pytest.raises(DependencyNotInstalled, match="pandas"):
        res.table  # noqa: B018


class _Interrupting(InProcessExecutor):
    """Runs points in-process and is 'killed' (Ctrl-C) when asked for point number ``stop``.

    At that moment it reads what is on disk, as a kill would leave it."""

    def __init__(self, stop: int, out: Path):
        self.stop, self.out, self.calls, self.on_disk = stop, out, 0, None

    def submit(self, fn, /, *args, **kwargs):
        if self.calls == self.stop:
            self.on_disk = _read_csv(self.out / "sweep.csv")
            raise KeyboardInterrupt
        self.calls += 1
        return super().submit(fn, *args, **kwargs)


def test_resume_after_an_interruption_runs_only_the_missing_points(tmp_path):
    scene = mj_teleop.load_scene("contact_wall", ["sim.duration=1.0"])
    grid = {"channel.T1": [0.05, 0.1, 0.15], "controller.kind": ["smc", "pd"]}
    whole = sweep(scene, grid, out=tmp_path / "whole")

    out = tmp_path / "cut"
    killer = _Interrupting(4, out)
    with pytest.raises(KeyboardInterrupt):
        sweep(scene, grid, executor=killer, out=out, write_every=0.0)
    assert [r["point"] for r in killer.on_disk] == ["0", "1", "2", "3"]  # written as they ran
    counter = _Interrupting(10**9, out)
    res = sweep(scene, grid, executor=counter, out=out, resume=True)
    assert counter.calls == 2 and res.resumed == 4 and res.ran == 2
    assert _without(_read_csv(out / "sweep.csv"), "wall_time") == \
        _without(_read_csv(tmp_path / "whole" / "sweep.csv"), "wall_time")
    assert res.table.drop(columns="wall_time").equals(whole.table.drop(columns="wall_time"))
    # A finished sweep resumes to nothing; the CLI says so.
    again = _Interrupting(10**9, out)
    assert sweep(scene, grid, executor=again, out=out, resume=True).ran == 0
    assert again.calls == 0


def test_the_cli_resumes_a_sweep_whose_rows_failed(tmp_path, monkeypatch, capsys):
    # A row with status error (here: forged, as a lost worker would leave it) is run again.
    monkeypatch.chdir(tmp_path)
    argv = ["sweep", "--grid", "channel.T1=0.05,0.1", "--jobs", "1", "--out", "sw", "-q",
            "--set", "sim.duration=1.0"]
    assert main(argv) == 0
    path = tmp_path / "sw" / "sweep.csv"
    first = path.read_text()
    lines = first.splitlines()
    lines[2] = lines[2].replace(",ok,", ",error,")
    path.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 0
    assert "(1 resumed, 1 run)" in capsys.readouterr().out
    assert _without(_read_csv(path), "wall_time") == _without(_read_csv(io_path(first)),
                                                              "wall_time")


def io_path(text: str) -> Path:
    import tempfile

    f = Path(tempfile.mkdtemp()) / "sweep.csv"
    f.write_text(text)
    return f


def test_spec_grammar():
    assert parse_spec("0.05:0.3:6") == [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
    assert parse_spec("0:1:11")[1] == 0.1  # rounded to 12 digits, as --set would write it
    assert parse_spec("10:1000:3:log") == [10.0, 100.0, 1000.0]
    assert parse_spec("smc,pd") == ["smc", "pd"]
    assert parse_spec("1, 2.5, true, \"a b\"") == [1, 2.5, True, "a b"]
    axes = parse_axes(["controller.kind=smc,pd", "channel.T1,channel.T2=0.1,0.2"],
                      ["wall.stiffness=100,300", "wall.damping=1,10"])
    assert axes == [Axis(("controller.kind",), (("smc",), ("pd",))),
                    Axis(("channel.T1", "channel.T2"), ((0.1, 0.1), (0.2, 0.2))),
                    Axis(("wall.stiffness", "wall.damping"), ((100, 1), (300, 10)))]
    pts = expand(mj_teleop.load_scene("contact_wall"), axes)
    assert len(pts) == 8
    assert pts[1].overrides == ["controller.kind=smc", "channel.T1=0.1", "channel.T2=0.1",
                                "wall.stiffness=300", "wall.damping=10"]  # last axis fastest
    assert pts[7].scene.controller.kind == "pd" and pts[7].scene.channel.T2 == 0.2
    with pytest.raises(SceneError, match="swept twice"):
        parse_axes(["channel.T1=0.1", "channel.T1=0.2"])
    # The API's mapping form gives the same axes as the flags.
    assert axes_from_grid({"controller.kind": "smc,pd"},
                          zip={"wall.stiffness": [100, 300], "wall.damping": "1,10"}) == \
        [axes[0], axes[2]]
    with pytest.raises(SceneError, match="same number"):
        axes_from_grid({"controller.kind": "smc"}, zip={"channel.T1": [0.1, 0.2],
                                                        "channel.T2": [0.1]})


def test_sweep_toml_reruns_the_same_points(tmp_path):
    scene = mj_teleop.load_scene("contact_wall", ["sim.duration=1.0", "wall.damping=3.0"])
    axes = parse_axes(["controller.kind=smc,pd"], ["channel.T1=0.1,0.2", "channel.T2=0.15,0.3"])
    sweep(scene, axes, out=tmp_path)
    status = runfolder.read_status(tmp_path)
    assert status["command"] == "sweep" and status["status"] == "ok"
    assert status["message"] == "4 of 4 points"  # 2 kinds x 2 zipped delays
    assert status["files"] == ["sweep.csv", "sweep.parquet", "sweep.toml"]
    assert_names_its_build(status)
    assert f"# made by: {describe()}\n" in (tmp_path / "sweep.toml").read_text()
    again_scene, again_axes = load_sweep_toml(tmp_path / "sweep.toml")
    assert again_axes == axes and again_scene == scene
    assert [p.hash for p in expand(again_scene, again_axes)] == \
        [p.hash for p in expand(scene, axes)]


def test_progress_bar_counts_failures_rate_and_eta():
    buf = io.StringIO()
    bar = ProgressBar("sweep", stream=buf, min_interval=0.0, counts=True)
    bar(0, 9, failed=0)
    import time

    time.sleep(0.01)
    bar(3, 9, failed=1)
    line = buf.getvalue().split("\r")[-1]
    assert " 3/9, 1 failed, " in line and "/s, ETA " in line
    plain = io.StringIO()
    ProgressBar("run", stream=plain)(5, 10)
    assert plain.getvalue() == "\rrun [###############---------------]  50.0%"


def test_an_interrupt_while_a_worker_starts_leaves_no_worker_behind(monkeypatch):
    # The race CI met (tests/test_bad_input.py's SIGTERM of a sweep): a signal after a
    # worker process had started and before the pool recorded it.  That worker was never
    # killed; it waited forever on its queue and kept the forkserver and the command's
    # stderr open.  Here the interrupt comes at that very point.
    import multiprocessing as mp
    import time

    from mj_teleop.sweep import executors

    real = executors._SignalSafePool._spawn_process

    def spawn_then_interrupt(self):
        real(self)
        self._processes.clear()  # started, not yet recorded
        time.sleep(2.0)  # the worker has unpickled its queues and waits on them
        raise KeyboardInterrupt

    monkeypatch.setattr(executors._SignalSafePool, "_spawn_process", spawn_then_interrupt)
    before = set(mp.active_children())
    with pytest.raises(KeyboardInterrupt), executors.open_executor(2) as (ex, _):
        ex.submit(time.sleep, 30.0)
    deadline = time.monotonic() + 10.0
    while set(mp.active_children()) - before and time.monotonic() < deadline:
        time.sleep(0.05)
    left = set(mp.active_children()) - before
    for proc in left:  # a regression fails here, instead of hanging pytest's exit on it
        proc.kill()
    assert not left


def test_a_signal_while_submit_starts_a_worker_is_raised_once_it_is_recorded(monkeypatch):
    # The window itself: SIGTERM's handler running inside the pool's spawn (the kernel may
    # give the signal to any thread; Python runs the handler in the main thread, there).
    # interrupts.held() keeps it until submit has started and recorded the worker, which
    # the interrupt then kills.
    import multiprocessing as mp
    import signal
    import time

    from mj_teleop import interrupts
    from mj_teleop.errors import Interrupted
    from mj_teleop.sweep import executors

    real = executors._SignalSafePool._spawn_process
    recorded = []

    def spawn_under_a_signal(self):
        interrupts._on_signal(signal.SIGTERM, None)  # the handler, as the kernel runs it
        real(self)
        recorded.append(len(self._processes))

    monkeypatch.setattr(executors._SignalSafePool, "_spawn_process", spawn_under_a_signal)
    before = set(mp.active_children())
    with interrupts.handling():
        with pytest.raises(Interrupted), executors.open_executor(2) as (ex, _):
            ex.submit(time.sleep, 30.0)
    assert recorded == [1]  # the spawn ran to its end, the worker recorded, then the raise
    deadline = time.monotonic() + 10.0
    while set(mp.active_children()) - before and time.monotonic() < deadline:
        time.sleep(0.05)
    left = set(mp.active_children()) - before
    for proc in left:
        proc.kill()
    assert not left


def test_a_plain_progress_bar_shows_its_eta_once_a_second_has_passed(monkeypatch):
    # issue 30: identify on OpenArm ran minutes with a bar and no estimate. A plain bar
    # (run, identify, analyze) adds the ETA from its rate since the first call, once
    # ETA_AFTER seconds have passed; the clock here is a fake one.
    from mj_teleop import progress

    now = [100.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    buf = io.StringIO()
    bar = ProgressBar("identify", stream=buf, min_interval=0.0)
    bar(0, 1000)
    now[0] += 0.5
    bar(10, 1000)
    assert "ETA" not in buf.getvalue()
    now[0] += 1.5  # 2 s for 100 ticks: 900 left take 18 s
    bar(100, 1000)
    assert buf.getvalue().split("\r")[-1].startswith("identify [###") \
        and ", ETA 0:18" in buf.getvalue().split("\r")[-1]
    now[0] += 7200.0
    bar(101, 1000)
    assert ", ETA 17:48:24" in buf.getvalue().split("\r")[-1]  # 899 x 7202 s / 101
    bar(1000, 1000)
    assert "ETA" not in buf.getvalue().split("\r")[-1]
