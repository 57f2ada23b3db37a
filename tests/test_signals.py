"""SIGINT and SIGTERM at every moment of a command, landing there every time (issue 28.8).

Each test sends a real signal from outside to a real ``mj-teleop`` process held at
the moment named (``tests/moments.py``), so none depends on how fast the machine is:
during the work the command exits 130/143 with one line and leaves the folder as it
was; after the work (main returned, atexit, the interpreter's teardown) the signal
never raises into whatever code runs then (CI once printed "Exception ignored in:
<module 'collections.abc'> ... KeyboardInterrupt" from a SIGINT while Python
finalised).
"""

from __future__ import annotations

import os
import shutil
import signal

import numpy as np
import pytest
from moments import signal_at
from test_bad_input import CONTACT, SHORT, snapshot

from mj_teleop import interrupts
from mj_teleop.cli import main
from mj_teleop.errors import Interrupted

SIGNALS = pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM],
                                  ids=["SIGINT", "SIGTERM"])
VIDEO = ["--video", "--width", "320", "--height", "180"]

#: moment: (hold, its nth call, extra args)
DURING_THE_WORK = {
    "parsing": ("argparse:ArgumentParser.parse_args", 1, []),
    "importing": ("import:mj_teleop.simulate", 1, []),  # (by the parser, before the work)
    "importing in the work": ("import:av", 1, VIDEO),  # PyAV: when the video is first made
    "simulating": ("mj_teleop.simulate_jointed:raise_if_pending", 1, []),
    "writing": ("mj_teleop.runfolder:write_run", 1, []),
    "rendering": ("mj_teleop.render.frames:FrameRenderer.render", 5, VIDEO),
    "before the swap": ("mj_teleop.runfolder:OutputFolder._swap", 1, []),
}


def _lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """What the run writes when nothing interrupts it (in-process)."""
    out = tmp_path_factory.mktemp("reference") / "r"
    assert main(["run", str(CONTACT), "--out", str(out), "-q", *SHORT]) == 0
    return out


def _same_run(folder, reference) -> None:
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        p.name for p in reference.iterdir())
    with np.load(folder / "trajectory.npz") as a, np.load(reference / "trajectory.npz") as b:
        assert a.files == b.files
        for k in a.files:
            assert np.array_equal(a[k], b[k]), k


@pytest.mark.slow
@pytest.mark.parametrize("moment", DURING_THE_WORK)
@SIGNALS
def test_a_signal_during_the_work_exits_130_or_143_in_one_line_leaving_the_folder_as_it_was(
        moment, sig, tmp_path, reference):
    hold, nth, extra = DURING_THE_WORK[moment]
    work = tmp_path / "work"
    shutil.copytree(reference, work / "r")  # an earlier run that must survive untouched
    before = snapshot(tmp_path)
    code, _, err = signal_at(hold, ["run", CONTACT, "--out", "r", "-q", *SHORT, *extra],
                             work, sig, nth=nth)
    assert code == 128 + sig, err
    lines = _lines(err)
    assert len(lines) == 1 and "interrupted" in lines[0] and "nothing was written" in lines[0], err
    assert snapshot(tmp_path) == before


@SIGNALS
def test_a_signal_just_after_the_folder_is_in_place_says_it_was_written(sig, tmp_path,
                                                                        reference):
    code, _, err = signal_at("after:mj_teleop.runfolder:OutputFolder._swap",
                             ["run", CONTACT, "--out", "r", "-q", *SHORT], tmp_path, sig)
    assert code == 128 + sig, err
    lines = _lines(err)
    assert len(lines) == 1 and "interrupted" in lines[0], err
    assert "r had been written whole; nothing else was" in lines[0], err
    _same_run(tmp_path / "r", reference)


@pytest.mark.parametrize("moment", ["returned", "atexit"])
@SIGNALS
def test_a_signal_after_the_command_ended_exits_at_once_in_one_line_its_output_kept(
        moment, sig, tmp_path, reference):
    # Not -q: what it printed to the pipe (block-buffered) must reach it before the exit.
    code, out, err = signal_at(moment, ["run", CONTACT, "--out", "r", *SHORT], tmp_path, sig)
    assert code == 128 + sig, err
    assert _lines(err) == [f"mj-teleop: interrupted ({'SIGINT' if sig == 2 else 'signal 15'})"
                           " after the command had ended; what it wrote stands"], err
    assert "wrote r/trajectory.npz" in out, out
    _same_run(tmp_path / "r", reference)


@SIGNALS
def test_a_signal_while_the_interpreter_wipes_its_modules_ends_it_without_a_word(
        sig, tmp_path, reference):
    # Python has reset its handlers by then (before its modules are destroyed): the
    # kernel's default action ends the process, by the signal, with nothing printed.
    code, _, err = signal_at("teardown", ["run", CONTACT, "--out", "r", "-q", *SHORT],
                             tmp_path, sig)
    assert code == -sig and err == "", (code, err)
    _same_run(tmp_path / "r", reference)


def test_a_signal_after_a_command_that_failed_exits_143_after_its_error(tmp_path):
    # A bad value ends the work first (its one line; exit 2 it would be), then SIGTERM
    # as it returns: the late line, 143, still nothing written.
    code, _, err = signal_at("returned", ["run", CONTACT, "--out", "r", "-q", *SHORT,
                                          "--set", "sim.duration=nope"], tmp_path,
                             signal.SIGTERM)
    assert code == 143, err
    lines = _lines(err)
    assert len(lines) == 2 and "sim.duration" in lines[0], err
    assert "after the command had ended" in lines[1], err
    assert list(tmp_path.iterdir()) == []


_TWICE = """
import os, signal, sys
from mj_teleop import interrupts
from mj_teleop.errors import Interrupted
with interrupts.handling(marked=True, program=True):
    try:
        with interrupts.working():
            if sys.argv[1] == "twice":
                os.kill(os.getpid(), signal.SIGTERM)
    except Interrupted:
        print("interrupted in the work", file=sys.stderr)
    print("its outcome")
    os.kill(os.getpid(), signal.SIGTERM)  # after the work: late, for the block's end
    print("the rest of main", file=sys.stderr)
print("never", file=sys.stderr)
"""


@pytest.mark.parametrize("first", ["once", "twice"])
def test_a_late_signal_adds_its_line_only_if_the_command_had_not_said_it_was_interrupted(
        first):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", _TWICE, first], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 143 and r.stdout == "its outcome\n", r
    want = (["interrupted in the work", "the rest of main"] if first == "twice" else
            ["the rest of main", "mj-teleop: interrupted (signal 15) after the command had "
             "ended; what it wrote stands"])
    assert _lines(r.stderr) == want, r.stderr


# ---------------------------------------------------------------------------
# In process: the caller's handlers get what came after the work
# ---------------------------------------------------------------------------


@pytest.fixture
def recorded():
    got: list[int] = []
    old = signal.signal(signal.SIGTERM, lambda signum, frame: got.append(signum))
    try:
        yield got
    finally:
        signal.signal(signal.SIGTERM, old)


def test_a_signal_after_the_work_of_a_callers_call_goes_to_the_callers_handler(recorded):
    with interrupts.handling(marked=True):
        with interrupts.working():
            pass
        os.kill(os.getpid(), signal.SIGTERM)  # late: remembered, not raised here
        assert recorded == []
    assert recorded == [signal.SIGTERM]  # sent again once the caller's handler is back
    assert signal.getsignal(signal.SIGTERM) is not interrupts._on_signal


def test_a_signal_before_the_work_starts_is_raised_as_it_starts(recorded):
    with interrupts.handling(marked=True):
        os.kill(os.getpid(), signal.SIGTERM)  # while the arguments are read: remembered
        with pytest.raises(Interrupted), interrupts.working():
            pytest.fail("the work must not start")
    assert recorded == []  # it was the command's, and the command had it


def test_a_caller_calling_main_gets_its_handlers_back(recorded, tmp_path, capsys):
    assert main(["run", str(CONTACT), "--out", str(tmp_path / "r"), "-q", *SHORT]) == 0
    os.kill(os.getpid(), signal.SIGTERM)
    assert recorded == [signal.SIGTERM]
