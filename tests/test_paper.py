"""``mj-teleop paper --quick``: the report, its figures, its claims, its runs, its bytes.

One module-scoped pair of runs (the library call and the command, into two folders)
serves every test; each test checks the report against something independent of the
code that wrote it: the run folders it ships, read back with ``runfolder.load_run``,
and the closed forms (1 − θ) f/K (eqs. (21), (28)) and L/(s + L) (eq. (34)).
"""

from __future__ import annotations

import io
import re

import numpy as np
import pytest
from conftest import assert_names_its_build

from mj_teleop import runfolder
from mj_teleop.cli import main
from mj_teleop.paper import CONFIRMED, NOT_CONFIRMED, NOT_TESTABLE, SETS, plan, write_paper
from mj_teleop.progress import ProgressBar
from mj_teleop.versions import describe

FIGURES = [f"fig{n}_{gs.key}.png" for gs in SETS for n in range(5, 12)]


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """The report written twice: by the library (with a progress bar) and by the command."""
    base = tmp_path_factory.mktemp("paper")
    stream = io.StringIO()
    bar = ProgressBar("paper", stream=stream, min_interval=0.0, counts=True)
    calls = []

    def progress(done, total, failed=None):
        calls.append((done, total))
        bar(done, total)

    write_paper(base / "a", quick=True, progress=progress)
    bar.close()
    assert main(["paper", "--quick", "-q", "--out", str(base / "b")]) == 0
    return base / "a", base / "b", calls, stream.getvalue()


@pytest.mark.slow
def test_every_figure_exists_and_is_a_png_the_report_shows(reports):
    a, _, _, _ = reports
    text = (a / "REPORT.md").read_text(encoding="utf-8")
    for name in FIGURES:
        data = (a / "figures" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"(figures/{name})" in text, name


@pytest.mark.slow
def test_every_claim_row_has_a_number_and_a_verdict(reports):
    a, _, _, _ = reports
    text = (a / "REPORT.md").read_text(encoding="utf-8")
    section = text.split("## Claims", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in section.splitlines() if re.match(r"^\| \d+ \|", r)]
    assert len(rows) >= 15
    verdicts = (CONFIRMED, NOT_CONFIRMED, NOT_TESTABLE)
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split(" | ")]
        numbers, verdict = cells[3:3 + len(SETS)], cells[3 + len(SETS)]
        for cell in numbers:
            assert re.search(r"\d", cell), row
        parts = [p.split(": ", 1)[-1] for p in verdict.split("; ")]
        assert all(p in verdicts for p in parts), row


@pytest.mark.slow
def test_the_report_names_version_command_and_scene_hashes(reports):
    import mj_teleop as mt

    a, _, _, _ = reports
    text = (a / "REPORT.md").read_text(encoding="utf-8")
    assert f"mj-teleop {mt.__version__}" in text
    assert f"- build: {describe()} " in text
    assert_names_its_build(runfolder.read_status(a))
    assert_names_its_build(runfolder.read_status(a / "runs" / "table2-pd"))
    assert "`mj-teleop paper --quick`" in text
    for name in ("table2-pd", "table2-smc", "scaled-pd", "scaled-smc"):
        scene, _ = runfolder.load_run(a / "runs" / name)
        assert scene.content_hash()[:16] in text, name


@pytest.mark.slow
def test_running_twice_gives_the_same_report_and_figures(reports):
    a, b, _, _ = reports
    assert (a / "REPORT.md").read_bytes() == (b / "REPORT.md").read_bytes()
    for name in FIGURES:
        assert (a / "figures" / name).read_bytes() == (b / "figures" / name).read_bytes(), name


@pytest.mark.slow
def test_the_run_folders_are_run_folders(reports, tmp_path):
    a, _, _, _ = reports
    assert runfolder.read_status(a)["command"] == "paper"
    for name in ("table2-pd", "table2-smc", "scaled-pd", "scaled-smc", "table2-theta-pd"):
        assert runfolder.read_status(a / "runs" / name)["status"] == "ok"
        runfolder.load_run(a / "runs" / name)
    kept = sorted((a / "runs" / "scaled-theta" / "runs").iterdir())
    assert kept and all(runfolder.read_status(k)["status"] == "ok" for k in kept)
    # mj-teleop plot reads one like any run.
    assert main(["plot", str(a / "runs" / "scaled-smc"), "--out", str(tmp_path / "p.png")]) == 0


@pytest.mark.slow
def test_progress_counts_every_task_of_the_plan(reports):
    _, _, calls, shown = reports
    total = len(plan(quick=True))
    assert calls[0] == (0, total) and calls[-1] == (total, total)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)
    assert f"{total}/{total}" in shown


def _settled(traj):
    t = traj.t
    return (t >= t[-1] - (t[-1] - t[0]) / 3) & traj.contact.astype(bool)


@pytest.mark.slow
def test_fig9_contact_error_is_the_closed_form_within_5_percent(reports):
    """Read back the sweep's kept runs: the settled x_m − x_s against (1 − θ) f_h/K."""
    a, _, _, _ = reports
    for gs in SETS:
        kept = sorted((a / "runs" / f"{gs.key}-theta" / "runs").iterdir())
        thetas = []
        for folder in kept:
            scene, traj = runfolder.load_run(folder)
            c = scene.controller
            assert c.kind == "smc" and c.theta_m == c.theta_s
            m = _settled(traj)
            assert m.sum() > 1000, folder
            f = traj.f_h[m].mean()
            expected = (1 - c.theta_m) * f / c.K_m
            if c.theta_m <= 0.8:
                assert (traj.x_m - traj.x_s)[m].mean() == pytest.approx(expected, rel=0.05)
            thetas.append(c.theta_m)
        assert max(thetas) >= 0.8 and min(thetas) == 0.0
        # pd: f/K.
        scene, traj = runfolder.load_run(a / "runs" / f"{gs.key}-theta-pd")
        m = _settled(traj)
        assert (traj.x_m - traj.x_s)[m].mean() == pytest.approx(
            traj.f_h[m].mean() / scene.controller.K_m, rel=0.05)


@pytest.mark.slow
def test_fig11_estimated_spectrum_is_the_observer_times_the_true_within_1_db(reports):
    """Spectra recomputed here with numpy's FFT from the smc run the report ships."""
    a, _, _, _ = reports
    for gs in SETS:
        scene, traj = runfolder.load_run(a / "runs" / f"{gs.key}-smc")
        w = 2 * np.pi * np.fft.rfftfreq(len(traj), traj.dt)
        for true, est, L in (("f_h", "f_h_hat", scene.controller.L_h),
                             ("f_e", "f_e_hat", scene.controller.L_e)):
            F, Fh = np.abs(np.fft.rfft(traj[true])), np.abs(np.fft.rfft(traj[est]))
            db = 20 * np.log10(np.maximum(F, 1e-300))
            m = (w > 0) & (db >= db[w > 0].max() - 40)
            assert m.sum() >= 10
            dev = 20 * np.log10(Fh[m] / (np.abs(L / (1j * w[m] + L)) * F[m]))
            assert np.abs(dev).max() < 1.0, (gs.key, true)


@pytest.mark.slow
def test_report_numbers_come_from_the_runs(reports):
    """A number the report quotes is the one the shipped run gives (Fig. 8's contact rms)."""
    a, _, _, _ = reports
    text = (a / "REPORT.md").read_text(encoding="utf-8")
    for gs in SETS:
        for kind in ("smc", "pd"):
            _, traj = runfolder.load_run(a / "runs" / f"{gs.key}-{kind}")
            c = traj.contact.astype(bool)
            rms = float(np.sqrt(np.mean((traj.x_m - traj.x_s)[c] ** 2)))
            assert f"{kind} {rms:.3g}" in text, (gs.key, kind, rms)


def test_a_bad_out_is_refused_before_anything_runs(tmp_path, capsys):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    assert main(["paper", "--quick", "--out", str(tmp_path / "mine")]) == 2
    assert "not written by mj-teleop" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "mine").iterdir()) == ["notes.txt"]
    assert not any(p.name.startswith(".mine.tmp") for p in tmp_path.iterdir())


