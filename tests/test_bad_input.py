"""Every input checked at the door: a table of bad inputs across the commands.

Each case states the command line, the files it is given, the exit code, what
the message must name, and the exact state of the working folder afterwards:
a snapshot (every path and the SHA-256 of every file) is taken before the
command and compared after it, so "nothing written" and "the folder as it was"
are checked to the byte, hidden temporary files included.  Interrupts are sent
as real signals to a real process.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from test_user_controller import plugin_path  # noqa: F401  (a fixture)

from mj_teleop.cli import main
from mj_teleop.trajectory import COLUMNS, Trajectory

SHORT = ["--set", "sim.duration=1.0", "--no-plot"]


def snapshot(root: Path) -> dict[str, str]:
    """Every path below ``root`` -> SHA-256 of its bytes ('dir' for folders)."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def run_cli(argv, capsys) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.err + captured.out


# ---------------------------------------------------------------------------
# Files that are not scenes, values no scene can have, profiles that do nothing
# ---------------------------------------------------------------------------

CONTACT = Path(__file__).resolve().parents[1] / "scenes" / "contact_wall.toml"


@dataclass
class Case:
    """``argv`` with {scene} for the scene file and {out} for the output folder."""

    scene: bytes | str | None  # the file {scene} holds (None: not created)
    argv: list[str]
    names: list[str]  # what the message must contain (the field, the file, ...)
    code: int = 2
    files: dict[str, bytes | str] = field(default_factory=dict)  # more files in the folder


def scene_text(**sections: str) -> str:
    return "\n".join(f"[{k}]\n{v}" for k, v in sections.items()) + "\n"


RUN = ["run", "{scene}", "--out", "{out}", "-q"]
ANALYZE = ["analyze", "{scene}", "--out", "{out}", "--points", "50"]
IDENTIFY = ["identify", "{scene}", "--out", "{out}"]

CASES: dict[str, Case] = {
    # 1. Files that are not scenes, for every command that reads one.
    **{f"{cmd[0]}: empty file": Case(b"", cmd, ["{scene}", "empty"])
       for cmd in (RUN, ANALYZE, IDENTIFY)},
    **{f"{cmd[0]}: binary file": Case(b"\x00\x01\x02[sim]\x00", cmd, ["{scene}", "binary"])
       for cmd in (RUN, ANALYZE, IDENTIFY)},
    **{f"{cmd[0]}: not UTF-8": Case("[sim]\nduration = 1.0 # caf\xe9\n".encode("latin-1"), cmd,
                                    ["{scene}", "not UTF-8"]) for cmd in (RUN, ANALYZE, IDENTIFY)},
    "run: only comments": Case("# nothing here\n\n", RUN, ["{scene}", "no sections"]),
    "run: only whitespace": Case("  \n\t\n", RUN, ["{scene}", "empty"]),
    "run: invalid TOML": Case("[sim\nduration = 1\n", RUN, ["{scene}", "not valid TOML"]),
    "run: top-level key": Case("duration = 1.0\n", RUN, ["{scene}", "unknown key 'duration'"]),
    "run: a folder as the scene": Case(None, ["run", "{tmp}", "--out", "{out}", "-q"],
                                       ["is a folder"]),
    "run: no such file": Case(None, RUN, ["{scene}", "no such scene file"]),
    "run: too large": Case("# " + "x" * (1 << 20) + "\n", RUN, ["{scene}", "too large"]),
    "analyze: no such shipped scene": Case(None, ["analyze", "contact_wal", "--out", "{out}"],
                                           ["contact_wal", "shipped scenes: "]),
    # 2. Numbers MuJoCo would drop or that no arm can have: refused at load, naming the bound.
    "human torque MuJoCo would zero": Case(
        scene_text(human='profile = "constant"\nvalue = 1e11'), RUN,
        ["human.value = 100000000000.0", "1e+07 N*m", "scene.LIMITS"]),
    "impedance command too large": Case(
        scene_text(human='kind = "impedance"\nK_h = 1e9\nprofile = "constant"\nvalue = 1.0'),
        RUN, ["human.value", "K_h times the intended angle", "1e+09 N*m"]),
    "trace beyond the torque bound": Case(
        scene_text(human='profile = "trace"\nfile = "big.csv"'), RUN,
        ["human.file", "would peak at 1e+08 N*m"], files={"big.csv": "0,0\n1,1e8\n"}),
    "gain beyond the bound": Case(scene_text(controller="K_m = 1e12"), RUN,
                                  ["controller.K_m = 1000000000000.0", "at most 1e+09"]),
    "dt too small": Case(scene_text(sim="dt = 1e-9\nduration = 0.001"), RUN,
                         ["sim.dt", "at least 1e-06"]),
    "wall too stiff": Case(scene_text(wall="stiffness = 1e12"), RUN,
                           ["wall.stiffness", "at most 1e+09 N/m"]),
    "inertia too small": Case(scene_text(plant="m_m = 1e-12"), RUN,
                              ["plant.m_m", "at least 1e-09"]),
    "nan by --set": Case(None, ["run", CONTACT, "--out", "{out}", "-q", "--set",
                                "controller.K_m=nan"], ["controller.K_m", "finite"]),
    "inf by --set": Case(None, ["run", CONTACT, "--out", "{out}", "-q", "--set",
                                "wall.damping=inf"], ["wall.damping", "finite"]),
    "nominal inertia zero": Case(scene_text(**{"controller.nominal": "m_s = 0.0"}), RUN,
                                 ["controller.nominal.m_s = 0.0", "> 0"]),
    # 3. Profiles that do nothing.
    "push ends before it starts": Case(
        scene_text(human='profile = "ramp"\nvalue = 0.3\nt_start = 2.0\nt_stop = 1.0'), RUN,
        ["human.t_stop = 1.0", "human.t_start = 2.0", "end before it starts"]),
    "push ends as it starts": Case(
        scene_text(human='profile = "ramp"\nvalue = 0.3\nt_start = 1.0\nt_stop = 1.0'), RUN,
        ["human.t_stop", "end before it starts"]),
    "push starts after the run": Case(
        scene_text(sim="duration = 1.0", human='profile = "step"\nvalue = 0.3\nt_start = 5.0'),
        RUN, ["human.t_start = 5.0", "sim.duration = 1.0"]),
    "sine above Nyquist": Case(scene_text(human='profile = "sine"\nfrequency = 600.0'), RUN,
                               ["human.frequency = 600.0", "Nyquist", "500 Hz"]),
    "multisine above Nyquist": Case(
        scene_text(human='profile = "multisine"\namplitude = 0.01\nfrequencies = [1.0, 700.0]'),
        RUN, ["human.frequencies", "Nyquist"]),
    "chirp above Nyquist": Case(
        scene_text(sim="dt = 0.01\nduration = 1.0",
                   human='profile = "chirp"\namplitude = 0.01\nf0 = 1.0\nf1 = 60.0'),
        RUN, ["human.f1 = 60.0", "50 Hz"]),
    # 4. Size.
    "trajectory beyond memory": Case(scene_text(sim="duration = 1e7"), RUN,
                                     ["sim.duration", "GiB", "sim.log_every >="]),
    "log_every zero": Case(scene_text(sim="log_every = 0"), RUN,
                           ["sim.log_every = 0", "from 1"]),
    "log_every not whole": Case(scene_text(sim="log_every = 1.5"), RUN,
                                ["sim.log_every = 1.5", "whole number"]),
    "log_every beyond the run": Case(scene_text(sim="duration = 0.01\nlog_every = 11"), RUN,
                                     ["sim.log_every = 11", "10 ticks"]),
    # 8. Traces: short excerpts, pinned contents.
    "trace row quoted short": Case(
        scene_text(human='profile = "trace"\nfile = "long.csv"'), RUN,
        ["human.file", "row 2: not numbers", "..."],
        files={"long.csv": "0,0\n" + "y" * 5000 + ",1\n"}),
    "trace changed since pinned": Case(
        scene_text(human='profile = "trace"\nfile = "p.csv"\nfile_sha256 = "' + "0" * 64 + '"'),
        RUN, ["human.file", "changed since"], files={"p.csv": "0,0\n1,0.1\n"}),
    "trace binary": Case(scene_text(human='profile = "trace"\nfile = "b.csv"'), RUN,
                         ["human.file", "not a text CSV"], files={"b.csv": b"\x00\x01"}),
    # 10. Correctness: library bounds, one θ check.
    "theta = 1": Case(scene_text(controller="theta_m = 1.0"), RUN,
                      ["controller.theta_m = 1.0", "[0, 1)"]),
    "unknown controller kind": Case(scene_text(controller='kind = "smcc"'), RUN,
                                    ["controller.kind = 'smcc'", "did you mean 'smc'"]),
    "a huge string value is quoted short": Case(scene_text(controller=f'kind = "{"k" * 500}"'),
                                                RUN, ["controller.kind", "..."]),
    # 5. Output paths refused before anything runs.
    "--out empty": Case(None, ["run", CONTACT, "--out", "", "-q"], ["--out ''", "empty"]),
    "--out is the working folder": Case(None, ["run", CONTACT, "--out", ".", "-q"],
                                        ["--out .", "working folder"]),
    "--out is a file": Case(None, ["run", CONTACT, "--out", "{tmp}/afile", "-q"],
                            ["afile", "not a folder"], files={"afile": "x"}),
    "--out under a file": Case(None, ["run", CONTACT, "--out", "{tmp}/afile/sub", "-q"],
                               ["afile", "not a writable folder"], files={"afile": "x"}),
    "--out a user's folder": Case(None, ["run", CONTACT, "--out", "{tmp}/data", "-q"],
                                  ["data", "not written by mj-teleop"],
                                  files={"data/notes.txt": "mine"}),
    "--video into a missing folder": Case(
        None, ["run", CONTACT, "--out", "{out}", "-q", "--video", "{tmp}/nope/v.mp4"],
        ["--video", "does not exist"]),
    "--video not an mp4": Case(None, ["run", CONTACT, "--out", "{out}", "-q", "--video",
                                      "{tmp}/v.avi"], ["--video", ".mp4"]),
    "--rrd is a folder": Case(None, ["run", CONTACT, "--out", "{out}", "-q", "--rrd", "{tmp}"],
                              ["--rrd", "is a folder"]),
    "--video odd width": Case(None, ["run", CONTACT, "--out", "{out}", "-q", "--video",
                                     "--width", "321"], ["width", "321"]),
    "--video unknown camera": Case(None, ["run", CONTACT, "--out", "{out}", "-q", "--video",
                                          "--camera", "sideways"], ["sideways", "overview"]),
    # 11. The operating system's refusals at the output: exit 2 naming the path and the
    # errno, nothing created (a parent folder included).
    "--out a name too long": Case(None, ["run", CONTACT, "--out", "{tmp}/n1/" + "x" * 300 + "/r",
                                         "-q", *SHORT], ["ENAMETOOLONG", "nothing was written"]),
    "--out where the kernel refuses": Case(None, ["run", CONTACT, "--out", "/proc/mj-x", "-q",
                                                  *SHORT], ["--out /proc/mj-x", "(ENOENT)"]),
    "--video where the kernel refuses": Case(
        None, ["run", CONTACT, "--out", "{tmp}/n1/n2/r", "-q", *SHORT, "--video",
               "/proc/mj-x.mp4", "--width", "160", "--height", "90"],
        ["--video /proc/mj-x.mp4", "(ENOENT)"]),
    # 12. Unbounded inputs, bounded before anything is allocated.
    "jitter beyond any delay": Case(None, ["run", CONTACT, "--out", "{out}", "-q", "--set",
                                           "channel.model=jitter", "--set",
                                           "channel.jitter=1e300"],
                                    ["channel.jitter = 1e+300", "at most 10000 s"]),
    "analyze a heavy tail's delay": Case(
        None, ["analyze", CONTACT, "--out", "{out}", "--set", "channel.model=jitter", "--set",
               "channel.jitter=1", "--set", "channel.distribution=pareto", "--set",
               "channel.shape=0.01"], ["--delay max", "beyond the 10000 s"]),
    "a channel too long for memory": Case(
        None, ["run", CONTACT, "--out", "{out}", "-q", "--set", "sim.dt=1e-6", "--set",
               "channel.T1=1000", "--set", "sim.duration=1"],
        ["channel.T1 = 1000.0", "packets in flight", "GiB"]),
    "a grid too large": Case(None, ["sweep", CONTACT, "--grid", "wall.stiffness=1:1000:1000000",
                                    "--out", "{out}", "-q"], ["count = 1000000", "100000"]),
    "a grid too large as a product": Case(
        None, ["sweep", CONTACT, "--grid", "wall.stiffness=1:1000:1000", "--grid",
               "wall.damping=1:10:1000", "--out", "{out}", "-q"], ["1000000 points"]),
    "--fps beyond the kept ticks": Case(None, ["run", CONTACT, "--out", "{out}", "-q",
                                               "--video", "--fps", "100000"],
                                        ["--fps 100000", "1000 a second"]),
    "--fps beyond log_every's ticks": Case(
        None, ["run", CONTACT, "--out", "{out}", "-q", "--set", "sim.log_every=100", "--video",
               "--fps", "30"], ["--fps 30", "10 a second"]),
    "a scene that is a device": Case(None, ["run", "/dev/zero", "--out", "{out}", "-q"],
                                     ["/dev/zero", "a character device"]),
    "a human trace that is a device": Case(
        scene_text(human='profile = "trace"\nfile = "/dev/zero"'), RUN,
        ["human.file", "a character device"]),
    "a channel trace that is a folder": Case(
        scene_text(channel='model = "trace"\ntrace = "dir.csv"'), RUN,
        ["channel.trace", "a folder"], files={"dir.csv/x": "0,0"}),
    # 13. A sweep file is checked like a scene.
    "sweep.toml: no values": Case(
        '[[sweep.axis]]\nkeys = ["wall.stiffness"]\nvalues = []\n[scene]\nname = "s"\n',
        ["sweep", "{scene}", "--out", "{out}", "-q"],
        ["sweep.axis[0].values = []", "non-empty"]),
    "sweep.toml: a point of two values for one key": Case(
        '[[sweep.axis]]\nkeys = ["wall.stiffness"]\nvalues = [[100, 1], [200, 2]]\n'
        '[scene]\nname = "s"\n', ["sweep", "{scene}", "--out", "{out}", "-q"],
        ["sweep.axis[0].values[0] = [100, 1]", "1 number(s)"]),
    "sweep.toml: keys a string": Case(
        '[[sweep.axis]]\nkeys = "wall.stiffness"\nvalues = [[100]]\n[scene]\nname = "s"\n',
        ["sweep", "{scene}", "--out", "{out}", "-q"], ["sweep.axis[0].keys = 'wall.stiffness'",
                                                        "list of scene keys"]),
    "sweep.toml: no axis": Case('[sweep]\n[scene]\nname = "s"\n',
                                ["sweep", "{scene}", "--out", "{out}", "-q"],
                                ["sweep.axis", "at least one"]),
    # 14. Holes between the parts.
    "compare: kind= inside a column": Case(None, ["compare", "--kinds", "tdpa(kind=smc)",
                                                  "--out", "{out}"],
                                           ["tdpa(kind=smc)", "kind= cannot change it"]),
    "compare: a column twice": Case(None, ["compare", "--kinds", "pd,pd", "--out", "{out}"],
                                    ["listed twice"]),
    "analyze --map over a word": Case(
        None, ["analyze", CONTACT, "--out", "{out}", "--map", "--map-x", "channel.model",
               "--map-y", "channel.T"], ["channel.model", "not a scene key"]),
}


def _fill(item, tmp: Path):
    return (str(item).replace("{scene}", str(tmp / "scene.toml"))
            .replace("{out}", str(tmp / "out")).replace("{tmp}", str(tmp)))


@pytest.mark.parametrize("case", CASES.values(), ids=CASES.keys())
def test_bad_input_exits_with_a_message_naming_it_and_writes_nothing(case, tmp_path, capsys,
                                                                     monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    if case.scene is not None:
        data = case.scene if isinstance(case.scene, bytes) else case.scene.encode("utf-8")
        (tmp_path / "scene.toml").write_bytes(data)
    for name, content in case.files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
    before = snapshot(tmp_path)
    code, message = run_cli([_fill(a, tmp_path) for a in case.argv], capsys)
    assert code == case.code, message
    for name in case.names:
        assert _fill(name, tmp_path) in message, message
    assert "Traceback" not in message and len(message) < 2000, message
    assert snapshot(tmp_path) == before  # nothing written, nothing removed, no temp files


# ---------------------------------------------------------------------------
# The output folder: replaced as a whole, never mixed, never a user's
# ---------------------------------------------------------------------------


@pytest.mark.slow
def test_a_new_run_replaces_the_whole_folder_of_an_earlier_one(tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli(["run", CONTACT, "--out", out, "-q", *SHORT, "--video", "--width", "160",
                    "--height", "90"], capsys)[0] == 0
    assert (out / "run.mp4").exists()
    assert run_cli(["run", CONTACT, "--out", out, "-q", *SHORT], capsys)[0] == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "scene.toml",
                                                    "status.json", "trajectory.npz"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no lock, temp or old folder left


def test_a_diverged_run_leaves_its_partial_run_and_no_metrics_of_another(tmp_path, capsys,
                                                                         write_scene):
    from test_cli import DIVERGING

    out = tmp_path / "out"
    assert run_cli(["run", CONTACT, "--out", out, "-q", *SHORT], capsys)[0] == 0
    path = write_scene(DIVERGING.format(m_hat=1.0))
    code, message = run_cli(["run", path, "--out", out, "-q"], capsys)
    assert code == 3, message
    assert sorted(p.name for p in out.iterdir()) == ["plot.png", "scene.toml", "status.json",
                                                    "trajectory.npz"]
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "diverged" and "v_m" in status["message"]
    assert not Trajectory.load(out / "trajectory.npz").complete


def test_a_run_folder_holding_a_users_file_is_left_alone(tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli(["run", CONTACT, "--out", out, "-q", *SHORT], capsys)[0] == 0
    (out / "my_notes.txt").write_text("keep me")
    before = snapshot(tmp_path)
    code, message = run_cli(["run", CONTACT, "--out", out, "-q", *SHORT], capsys)
    assert code == 2 and "my_notes.txt" in message and "did not write" in message
    assert snapshot(tmp_path) == before


def test_a_second_writer_of_the_same_folder_is_refused(tmp_path, capsys):
    from mj_teleop.runfolder import folder_lock

    out = tmp_path / "out"
    with folder_lock(out):
        before = snapshot(tmp_path)
        code, message = run_cli(["run", CONTACT, "--out", out, "-q", *SHORT], capsys)
        assert code == 2 and "another mj-teleop command is writing" in message
        assert snapshot(tmp_path) == before
    assert not (tmp_path / ".out.lock").exists()


@pytest.mark.slow
def test_a_trace_is_copied_into_the_run_folder_which_reproduces_the_run_anywhere(
        tmp_path, capsys, monkeypatch):
    src = tmp_path / "src"
    src.mkdir()
    (src / "push.csv").write_text("t,value\n0,0\n0.2,0.1\n1.0,0.1\n")
    (src / "scene.toml").write_text('[sim]\nduration = 1.0\n[human]\nprofile = "trace"\n'
                                    'file = "push.csv"\n')
    out = tmp_path / "out"
    assert run_cli(["run", src / "scene.toml", "--out", out, "-q"], capsys)[0] == 0
    assert (out / "human_trace.csv").read_bytes() == (src / "push.csv").read_bytes()
    assert 'file = "human_trace.csv"' in (out / "scene.toml").read_text()
    (src / "push.csv").unlink()  # the original is gone: the folder is self-contained
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    again = tmp_path / "again"
    assert run_cli(["run", out / "scene.toml", "--out", again, "-q"], capsys)[0] == 0
    assert (again / "trajectory.npz").read_bytes() == (out / "trajectory.npz").read_bytes()
    # An edited copy is reported, not silently replayed.
    (out / "human_trace.csv").write_text("t,value\n0,0\n1,0.3\n")
    code, message = run_cli(["run", out / "scene.toml", "--out", tmp_path / "x", "-q"], capsys)
    assert code == 2 and "changed since" in message


def test_a_trace_that_does_not_cover_the_run_warns_in_one_line(tmp_path, capsys):
    (tmp_path / "short.csv").write_text("0,0\n0.3,0.1\n")
    (tmp_path / "s.toml").write_text('[sim]\nduration = 1.0\n[human]\nprofile = "trace"\n'
                                     'file = "short.csv"\n')
    code, message = run_cli(["run", tmp_path / "s.toml", "--out", tmp_path / "o", "-q"], capsys)
    assert code == 0
    warnings = [line for line in message.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "covers 0-0.3 s" in warnings[0], message


def test_no_mujoco_log_file_and_no_mujoco_lines_on_a_diverging_run(tmp_path, capsys,
                                                                   monkeypatch, write_scene):
    from test_cli import DIVERGING

    monkeypatch.chdir(tmp_path)
    path = write_scene(DIVERGING.format(m_hat=1.0))
    code, message = run_cli(["run", path, "--out", tmp_path / "o", "-q"], capsys)
    assert code == 3
    assert "WARNING" not in message and not (tmp_path / "MUJOCO_LOG.TXT").exists()


# ---------------------------------------------------------------------------
# Damaged run folders (render, and anything that loads one)
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def good_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("good") / "run"
    assert main(["run", str(CONTACT), "--out", str(out), "-q", *SHORT]) == 0
    return out


def _npz_with(path: Path, **changes) -> None:
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    np.savez(path, **arrays)


def _damage(kind: str, run: Path) -> None:
    npz = run / "trajectory.npz"
    if kind == "truncated":
        npz.write_bytes(npz.read_bytes()[:1000])
    elif kind == "not a zip":
        npz.write_bytes(b"hello, this is not a zip file")
    elif kind == "missing column":
        _npz_with(npz, f_e=None)
    elif kind == "text column":
        _npz_with(npz, x_s=np.array(["a"] * 1000))
    elif kind == "object column":
        arrays = dict(np.load(npz, allow_pickle=False))
        arrays["u_m"] = np.array([object()] * 1000, dtype=object)
        np.savez(npz, **arrays)
    elif kind == "non-finite":
        x = np.load(npz)["v_s"].copy()
        x[123] = np.nan
        _npz_with(npz, v_s=x)
    elif kind == "zero ticks":
        _npz_with(npz, **{c: np.load(npz)[c][:0] for c in COLUMNS})
    elif kind == "columns of unequal length":
        _npz_with(npz, f_h=np.load(npz)["f_h"][:-1])
    elif kind == "scene edited":
        toml = run / "scene.toml"
        toml.write_text(toml.read_text().replace("stiffness = 100.0", "stiffness = 300.0"))
    elif kind == "scene missing":
        (run / "scene.toml").unlink()
    elif kind == "trajectory missing":
        npz.unlink()
    elif kind == "scene not a scene":
        (run / "scene.toml").write_bytes(b"\x00\x00")


DAMAGE = {
    "truncated": "not a readable trajectory",
    "not a zip": "not a readable trajectory",
    "missing column": "missing column(s) f_e",
    "text column": "column x_s has dtype",
    "object column": "column u_m is not numeric",
    "non-finite": "v_s is not finite at tick 123",
    "zero ticks": "no ticks",
    "columns of unequal length": "column f_h has 999 ticks, t has 1000",
    "scene edited": "is not the scene",
    "scene missing": "no scene.toml",
    "trajectory missing": "no trajectory.npz",
    "scene not a scene": "binary",
}


@pytest.mark.parametrize("kind", DAMAGE, ids=DAMAGE.keys())
def test_render_refuses_a_damaged_run_folder_naming_the_problem(kind, good_run, tmp_path,
                                                               capsys):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(good_run, run)
    _damage(kind, run)
    before = snapshot(tmp_path)
    code, message = run_cli(["render", run, "--rrd"], capsys)
    assert code == 2, message
    assert DAMAGE[kind] in message, message
    assert "allow_pickle" not in message and "Traceback" not in message
    assert snapshot(tmp_path) == before


def test_render_of_a_missing_folder_is_refused(tmp_path, capsys):
    code, message = run_cli(["render", tmp_path / "nowhere", "--rrd"], capsys)
    assert code == 2 and "no such run folder" in message


# Interrupts, a real signal to a real process at each stage of a run: tests/test_signals.py


# ---------------------------------------------------------------------------
# The file system's own refusals: a full disk, a read-only folder (a real tmpfs)
# ---------------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path):
    """A 384 kB tmpfs (root can mount one; elsewhere the test is skipped, saying why)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=384k", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill_disk(disk: Path, leave: int = 0) -> None:
    """Fill the disk to within ``leave`` bytes."""
    with open(disk / "filler", "wb") as f:
        try:
            while True:
                f.write(b"\0" * 4096)
                f.flush()
                if leave and os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize <= leave:
                    return
        except OSError:
            return


@pytest.mark.slow
@pytest.mark.parametrize("argv", [
    ["run", CONTACT, "--out", "{disk}/n1/n2/r", "-q", "--set", "sim.duration=4"],
    ["compare", CONTACT, "--kinds", "smc,pd", "--set", "sim.duration=3",
     "--out", "{disk}/c/d"],
    ["analyze", CONTACT, "--out", "{disk}/a/b", "--points", "400"],
], ids=["run", "compare", "analyze"])
def test_a_full_disk_is_exit_2_naming_enospc_and_leaves_the_disk_as_it_was(
        argv, small_disk, capsys):
    _fill_disk(small_disk, leave=16 << 10)
    before = snapshot(small_disk)
    code, message = run_cli([str(a).replace("{disk}", str(small_disk)) for a in argv], capsys)
    assert code == 2, message
    assert "No space left on device (ENOSPC)" in message and "nothing was written" in message
    assert "Traceback" not in message
    assert snapshot(small_disk) == before  # no partial file, no parent folder


def test_a_sweep_on_a_full_disk_keeps_whole_rows_for_resume_and_no_half_written_point(
        small_disk, capsys):
    out = small_disk / "sw"
    argv = ["sweep", CONTACT, "--set", "sim.duration=1", "--set", "human.t_start=0.1",
            "--grid", "wall.stiffness=100,200,300,400,500,600,700,800", "--keep-runs",
            "--jobs", "1", "-q", "--out", str(out)]
    code, message = run_cli(argv, capsys)
    assert code == 2 and "(ENOSPC)" in message, message
    rows = (out / "sweep.csv").read_text().splitlines()[1:]
    assert 0 < len(rows) < 8 and "--resume" in message
    runs = sorted((out / "runs").iterdir())
    # every kept point folder is whole: its status lists exactly what it holds
    assert len(runs) == len(rows)
    for run in runs:
        status = json.loads((run / "status.json").read_text())
        assert sorted(p.name for p in run.iterdir()) == sorted([*status["files"], "status.json"])
    assert not [p for p in out.rglob(".*") if p.name.startswith(".")]  # no temporary files
    (small_disk / "filler").unlink(missing_ok=True)


def test_plot_of_a_read_only_run_folder_is_exit_2_and_plot_out_elsewhere_works(
        small_disk, good_run, tmp_path, capsys):
    import shutil

    ro = small_disk / "run"
    shutil.copytree(good_run, ro)
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
    code, message = run_cli(["plot", ro], capsys)
    assert code == 2 and "Read-only file system (EROFS)" in message, message
    code, message = run_cli(["plot", ro, "--out", tmp_path / "p.png"], capsys)
    assert code == 0, message
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_an_unreachable_dask_scheduler_leaves_no_folder(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.chdir(tmp_path)
    code, message = run_cli(["sweep", CONTACT, "--grid", "wall.stiffness=100,200",
                             "--executor", "tcp://127.0.0.1:9", "--out", "o/sw", "-q"], capsys)
    assert code == 2 and "cannot reach a Dask scheduler" in message
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------
# Files outside the folder: resolved once, copied in, pinned
# ---------------------------------------------------------------------------


def _channel_trace_scene(folder: Path) -> Path:
    import shutil

    scenes = folder / "scenes"
    scenes.mkdir()
    shutil.copy(CONTACT, scenes / "contact_wall.toml")
    (scenes / "tr.csv").write_text("send_time,delay\n" + "".join(
        f"{t / 100:.2f},{0.05 + 0.01 * (t % 3):.2f}\n" for t in range(400)))
    return scenes / "contact_wall.toml"


@pytest.mark.slow
def test_a_channel_trace_is_copied_pinned_and_its_folder_plots_without_the_original(
        tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _channel_trace_scene(tmp_path)
    trace = ["--set", "channel.model=trace", "--set", "channel.trace=tr.csv",
             "--set", "sim.duration=3"]
    assert run_cli(["run", "scenes/contact_wall.toml", *trace, "--out", "r1", "-q"],
                   capsys)[0] == 0
    text = (tmp_path / "r1" / "scene.toml").read_text()
    assert 'trace = "channel_trace.csv"' in text and "trace_sha256 = " in text
    assert (tmp_path / "r1" / "channel_trace.csv").read_bytes() == \
        (tmp_path / "scenes" / "tr.csv").read_bytes()
    (tmp_path / "scenes" / "tr.csv").unlink()  # the folder holds everything it needs
    assert run_cli(["plot", "r1", "--out", "p.png"], capsys)[0] == 0
    assert run_cli(["run", "r1/scene.toml", "--out", "r2", "-q"], capsys)[0] == 0
    assert (tmp_path / "r2" / "trajectory.npz").read_bytes() == \
        (tmp_path / "r1" / "trajectory.npz").read_bytes()
    with open(tmp_path / "r1" / "channel_trace.csv", "a") as f:
        f.write("9.99,0.5\n")
    code, message = run_cli(["run", "r1/scene.toml", "--out", "r3", "-q"], capsys)
    assert code == 2 and "channel.trace" in message and "changed since" in message
    assert not (tmp_path / "r3").exists()


@pytest.mark.slow
def test_a_relative_trace_of_a_relatively_loaded_scene_sweeps_and_resumes_by_content(
        tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _channel_trace_scene(tmp_path)
    argv = ["sweep", "scenes/contact_wall.toml", "--set", "channel.model=trace", "--set",
            "channel.trace=tr.csv", "--set", "sim.duration=2", "--grid",
            "wall.stiffness=100,200", "--jobs", "1", "-q", "--out", "sw"]
    code, message = run_cli(argv, capsys)
    assert code == 0, message  # it read scenes/tr.csv, not scenes/scenes/tr.csv
    assert (tmp_path / "sw" / "channel_trace.csv").exists()
    first = (tmp_path / "sw" / "sweep.csv").read_text()
    # An edited trace is a different point: --resume runs it again rather than reuse a row.
    with open(tmp_path / "scenes" / "tr.csv", "a") as f:
        f.write("4.00,0.30\n")
    code, message = run_cli([*argv, "--resume"], capsys)
    assert code == 2 and "a different sweep" in message  # the folder's copy is pinned
    code, message = run_cli([*argv[:-1], "sw2"], capsys)
    assert code == 0, message
    second = (tmp_path / "sw2" / "sweep.csv").read_text()
    hashes = [{line.split(",")[-1] for line in t.splitlines()[1:]} for t in (first, second)]
    assert not hashes[0] & hashes[1]


def test_with_overrides_of_a_relative_human_trace_reads_the_same_file(tmp_path, monkeypatch):
    import mj_teleop as mt

    (tmp_path / "sc").mkdir()
    (tmp_path / "sc" / "push.csv").write_text("0,0\n1,0.1\n20,0.1\n")
    (tmp_path / "sc" / "s.toml").write_text('[human]\nprofile = "trace"\nfile = "push.csv"\n')
    monkeypatch.chdir(tmp_path)
    scene = mt.load_scene("sc/s.toml")
    again = scene.with_overrides(["wall.stiffness=200"])
    assert again.trace_path() == scene.trace_path() == tmp_path / "sc" / "push.csv"


# ---------------------------------------------------------------------------
# --resume and sweep folders: checked, never trusted
# ---------------------------------------------------------------------------

SWEEP = ["sweep", CONTACT, "--set", "sim.duration=1", "--set", "human.t_start=0.1",
         "--jobs", "1", "-q"]


def test_resume_refuses_the_folder_of_another_sweep_and_leaves_it_as_it_was(tmp_path, capsys):
    out = tmp_path / "sw"
    assert run_cli([*SWEEP, "--grid", "wall.stiffness=100,200", "--keep-runs", "--out", out],
                   capsys)[0] == 0
    before = snapshot(tmp_path)
    code, message = run_cli([*SWEEP, "--grid", "wall.damping=1,2", "--out", out, "--resume"],
                            capsys)
    assert code == 2 and "holds a different sweep" in message and "wall.damping" in message
    assert snapshot(tmp_path) == before


def test_resume_refuses_a_sweep_toml_edited_by_hand(tmp_path, capsys):
    out = tmp_path / "sw"
    assert run_cli([*SWEEP, "--grid", "wall.stiffness=100,200", "--out", out], capsys)[0] == 0
    toml = out / "sweep.toml"
    import re

    edited = re.sub(r"^values = .*$", "values = [[100], [300]]", toml.read_text(), flags=re.M)
    assert edited != toml.read_text()
    toml.write_text(edited)
    before = snapshot(tmp_path)
    code, message = run_cli(["sweep", toml, "--out", out, "--resume", "-q"], capsys)
    assert code == 2 and "edited after the sweep wrote it" in message
    assert snapshot(tmp_path) == before


def test_the_library_sweep_refuses_a_users_folder_like_the_command(tmp_path):
    import mj_teleop as mt
    from mj_teleop.errors import SceneError

    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "sweep.csv").write_text("my own table\n")
    before = snapshot(tmp_path)
    with pytest.raises(SceneError, match="not empty and holds no sweep"):
        mt.sweep(mt.load_scene("contact_wall"), {"wall.stiffness": [100, 200]},
                 out=tmp_path / "mine")
    assert snapshot(tmp_path) == before


# ---------------------------------------------------------------------------
# Holes between the parts
# ---------------------------------------------------------------------------


@pytest.mark.usefixtures("plugin_path")
def test_tdpa_runs_over_a_users_kind_which_gets_its_own_packet():
    import mj_teleop as mt

    scene = mt.load_scene("contact_wall", ["controller.kind=tdpa",
                                           "controller.base=pos_force", "sim.duration=3"])
    traj = mt.run(scene)  # pos_force reads received.f_hat: a named packet
    base = mt.run(mt.load_scene("contact_wall", ["controller.kind=pos_force",
                                                 "sim.duration=3"]))
    assert len(traj) == 3000 and np.isfinite(traj.x_s).all()
    np.testing.assert_allclose(traj.x_s[:500], base.x_s[:500])  # free motion: the layer idles


@pytest.mark.slow
def test_compare_of_two_scenes_with_the_same_name_keeps_both(tmp_path, capsys):
    import shutil

    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        shutil.copy(CONTACT, tmp_path / d / "contact_wall.toml")
    out = tmp_path / "cmp"
    code, message = run_cli(["compare", tmp_path / "a" / "contact_wall.toml",
                             tmp_path / "b" / "contact_wall.toml", "--kinds", "pd",
                             "--set", "sim.duration=2", "--out", out], capsys)
    assert code == 0, message
    table = (out / "compare.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in table[1:]] == ["a-contact_wall", "b-contact_wall"]
    assert sorted(p.name for p in out.glob("*.png")) == ["compare_a-contact_wall.png",
                                                         "compare_b-contact_wall.png"]


# ---------------------------------------------------------------------------
# The Python API: arguments checked at the door, with the library's own errors
# ---------------------------------------------------------------------------


def _api_cases():
    import concurrent.futures as cf
    import dataclasses

    import mj_teleop as mt
    from mj_teleop.compare import compare

    scene = mt.load_scene("contact_wall", ["sim.duration=1", "human.t_start=0.1"])

    class RaisingExecutor:
        def submit(self, fn, *args):
            raise RuntimeError("the pool is closed")

    class NotAFuture:
        def submit(self, fn, *args):
            return ValueError("a point failed")

    return {
        "run a scene name": (lambda: mt.run("contact_wall"), "scene = 'contact_wall'"),
        "run a progress that is not callable": (lambda: mt.run(scene, progress=3),
                                                "progress = 3"),
        "run controllers that are not a pair": (lambda: mt.run(scene, controllers=(1,)),
                                                "controllers"),
        "run controllers without the interface": (
            lambda: mt.run(scene, controllers=(object(), object())), "has no method"),
        "run env_torque of the wrong length": (lambda: mt.run(scene, env_torque=[0.0]),
                                               "env_torque"),
        "reference_run a dict": (lambda: mt.reference_run({}), "scene = {}"),
        "sweep a scene name": (lambda: mt.sweep("contact_wall", {"wall.stiffness": [1]}),
                               "scene = 'contact_wall'"),
        "sweep an executor without submit": (
            lambda: mt.sweep(scene, {"wall.stiffness": [100]}, executor=object()),
            "executor"),
        "sweep an executor whose submit raises": (
            lambda: mt.sweep(scene, {"wall.stiffness": [100]}, executor=RaisingExecutor()),
            "executor.submit raised RuntimeError"),
        "sweep an executor returning an exception": (
            lambda: mt.sweep(scene, {"wall.stiffness": [100]}, executor=NotAFuture()),
            "not a concurrent.futures.Future"),
        "sweep with no values": (lambda: mt.sweep(scene, {"wall.stiffness": []}),
                                 "no values"),
        "compare a string of scenes": (lambda: compare("contact_wall"), "scenes = "),
        "compare an unknown kind": (lambda: compare([scene], ["nope"]), "'nope'"),
        "compare an executor without map": (lambda: compare([scene], ["pd"],
                                                            executor=cf.Future()), "executor"),
        "Scene.replace a seed of 1.5": (
            lambda: scene.replace(sim=dataclasses.replace(scene.sim, seed=1.5)),
            "sim.seed = 1.5"),
        "Scene.replace an unknown section": (lambda: scene.replace(walls=None),
                                             "not a section"),
        "Scene.replace a section of the wrong kind": (lambda: scene.replace(wall={}),
                                                      "[wall] must be a WallConfig"),
    }


@pytest.mark.parametrize("name", list(_api_cases()))
def test_the_python_api_refuses_a_bad_argument_naming_it(name):
    from mj_teleop.errors import MjTeleopError

    call, names = _api_cases()[name]
    with pytest.raises(MjTeleopError) as info:
        call()
    assert names in str(info.value), str(info.value)


# ---------------------------------------------------------------------------
# Signals that always stop, and leave nothing half-done
# ---------------------------------------------------------------------------


def _signal_during(argv: list[str], cwd: Path, hold: str, sig: int,
                   nth: int = 1) -> tuple[int, str]:
    """``sig`` sent once the command is held at ``hold`` (tests/moments.py): it lands
    there whatever the machine's load (a file watched and a sleep raced the command)."""
    from moments import signal_at

    code, _, stderr = signal_at(hold, argv, cwd, sig, nth=nth)
    return code, stderr


@pytest.mark.slow
def test_an_interrupt_takes_back_the_parent_folders_a_run_made(tmp_path):
    code, stderr = _signal_during(
        ["run", CONTACT, "--out", "n1/n2/r", "-q", *SHORT], tmp_path,
        "mj_teleop.simulate_jointed:raise_if_pending", signal.SIGINT)
    assert code == 130 and "interrupted" in stderr, stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_sigterm_stops_a_sweep_pool_without_waiting_for_its_running_points(tmp_path):
    # Each point simulates 600 s (about 10 s of work): a pool that waited for the two
    # running points would finish them and write their rows.
    out = tmp_path / "sw"
    code, stderr = _signal_during(
        ["sweep", CONTACT, "--set", "sim.duration=600", "--grid",
         "wall.stiffness=100,200,300,400", "--jobs", "2", "-q", "--out", out], tmp_path,
        "after:mj_teleop.sweep.executors:_SignalSafePool.submit", signal.SIGTERM, nth=2)
    assert code == 143, stderr
    assert "interrupted (signal 15)" in stderr and "--resume" in stderr
    assert "nothing was written" not in stderr  # the sweep told it; main does not again
    assert (out / "sweep.csv").read_text().count("\n") == 1  # the header: no point finished
    assert json.loads((out / "status.json").read_text())["status"] == "partial"


@pytest.mark.slow
def test_sigterm_during_the_paper_report_leaves_its_folder_as_it_was(tmp_path, good_run):
    import shutil

    out = tmp_path / "paper"
    shutil.copytree(good_run, out)  # an earlier folder of ours, to be kept
    before = snapshot(tmp_path)
    code, stderr = _signal_during(
        ["paper", "--quick", "-q", "--out", out], tmp_path,
        "after:mj_teleop.runfolder:write_run", signal.SIGTERM)  # its first run written
    assert code == 143 and "interrupted" in stderr, stderr
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("where", ["current_umask", "mkdtemp"])
def test_a_signal_just_after_the_temporary_folder_is_made_takes_it_back(tmp_path, monkeypatch,
                                                                        where):
    # The race the subprocess test above met under CI's load: SIGINT landed after
    # mkdtemp had made .r.tmp-* and before OutputFolder held its name, and n1/n2 stayed.
    import tempfile

    from mj_teleop import runfolder

    real_mkdtemp = tempfile.mkdtemp

    def mkdtemp_then_signal(*args, **kwargs):
        real_mkdtemp(*args, **kwargs)
        raise KeyboardInterrupt

    def umask_signal():
        raise KeyboardInterrupt

    if where == "mkdtemp":
        monkeypatch.setattr(runfolder.tempfile, "mkdtemp", mkdtemp_then_signal)
    else:
        monkeypatch.setattr(runfolder, "current_umask", umask_signal)
    with pytest.raises(KeyboardInterrupt), runfolder.OutputFolder(tmp_path / "n1" / "n2" / "r",
                                                                  "run"):
        pass
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_signal_a_callback_swallowed_still_keeps_the_folder_from_being_replaced(tmp_path):
    # An exception raised in __del__ is printed and dropped by the interpreter; the
    # signal is remembered, and the folder swap refuses to happen.
    from mj_teleop import interrupts
    from mj_teleop.errors import Interrupted
    from mj_teleop.runfolder import OutputFolder

    class Swallows:
        def __del__(self):
            interrupts._on_signal(signal.SIGTERM, None)  # raises here, swallowed

    with interrupts.handling():
        with pytest.raises(Interrupted), OutputFolder(tmp_path / "out", "run") as tmp:
            (tmp / "x").write_text("1")
            Swallows()  # collected at once: the interrupt is lost to the block
        assert interrupts.pending() == signal.SIGTERM
    assert list(tmp_path.iterdir()) == []
    assert interrupts.pending() is None


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_a_library_turned_into_its_own_error_still_exits_as_interrupted(
        sig, tmp_path, capsys, monkeypatch, request):
    # A signal inside matplotlib's Agg renderer came out as "ValueError: Invalid bounding
    # box" (seen in CI: SIGINT while a video's panels were drawn): exit 128 + signal,
    # one line, and the folder of an earlier run is left as it was.
    from mj_teleop.cli import run as cli_run
    from mj_teleop.errors import Interrupted

    if signal.getsignal(sig) == signal.SIG_IGN:
        # A test run that inherited SIGINT ignored (a background job of a script: `nohup
        # .ci/run &`) keeps it ignored in the command, by design (interrupts' docstring),
        # so the signal would never arrive; this case is about the signal's path, so the
        # process has Python's own handler meanwhile.
        previous = signal.signal(sig, signal.default_int_handler)
        request.addfinalizer(lambda: signal.signal(sig, previous))
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")

    def drawing(args):
        try:
            os.kill(os.getpid(), sig)  # the handler raises here, in the main thread
            time.sleep(5)
        except (KeyboardInterrupt, Interrupted):
            raise ValueError("Invalid bounding box") from None  # what the C++ made of it
        raise AssertionError("the signal did not arrive")

    monkeypatch.setattr(cli_run, "run_main", drawing)
    assert main(["run", "contact_wall", "--out", str(out), "-q"]) == 128 + sig
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err and "bounding box" not in err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    # Without a signal, a library's error is still a traceback (a bug, not a refusal).
    monkeypatch.setattr(cli_run, "run_main", lambda args: int("x"))
    with pytest.raises(ValueError, match="invalid literal"):
        main(["run", "contact_wall", "-q"])
