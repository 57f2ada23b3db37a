"""The plot of a run (plot.py): decimation against a plain loop, the drawn data, the PNG's
bytes, and ``mj-teleop plot``.

The trajectories are synthetic (known peaks and contact intervals), so no simulation runs.
"""

from __future__ import annotations

import numpy as np
import pytest

from mj_teleop import cli, plot
from mj_teleop.files import png_bytes
from mj_teleop.scene import load_scene, to_toml
from mj_teleop.trajectory import COLUMNS, Trajectory


def synthetic(n: int = 20_001, dt: float = 0.001, seed: int = 3) -> Trajectory:
    """A 20 s run at 1 ms: smooth signals with one-tick spikes, and two contact intervals."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    cols = {c: np.sin(2 * np.pi * (0.1 + 0.05 * i) * t) + 0.01 * rng.standard_normal(n)
            for i, c in enumerate(COLUMNS)}
    cols["t"] = t
    cols.update({c: cols[c] > 0 for c in ("fresh_m2s", "fresh_s2m")})  # boolean columns
    cols["f_e"][int(0.39 * n)] = 5.0  # a one-tick peak the picture must keep
    cols["f_h_hat"][int(0.62 * n)] = -4.0
    contact = np.zeros(n, dtype=bool)
    contact[2_000:5_000] = True
    contact[9_000:9_001] = True  # one tick
    contact[15_000:] = True  # to the end
    cols["contact"] = contact
    return Trajectory(columns=cols)


def reference_minmax(t, y, bins):
    """decimate_minmax as a plain loop: equal runs of ceil(n / bins), the last one short."""
    n = len(t)
    size = -(-n // bins)
    keep = []
    for start in range(0, bins * size, size):
        idx = list(range(start, min(start + size, n))) or [n - 1]
        lo = min(idx, key=lambda i: (y[i], i))
        hi = max(idx, key=lambda i: (y[i], -i))
        keep += sorted((lo, hi))
    return t[keep], y[keep]


@pytest.mark.parametrize("n, bins", [(20_001, 900), (1_000, 37), (64, 8)])
def test_decimation_keeps_each_bins_min_and_max_in_time_order(n, bins):
    rng = np.random.default_rng(n)
    t = np.arange(n) * 1e-3
    y = rng.standard_normal(n)
    td, yd = plot.decimate_minmax(t, y, bins)
    tr, yr = reference_minmax(t, y, bins)
    assert np.array_equal(td, tr) and np.array_equal(yd, yr)
    assert np.all(np.diff(td) >= 0)
    assert yd.max() == y.max() and yd.min() == y.min()
    assert len(td) == 2 * bins


def test_decimation_leaves_short_lines_alone():
    t, y = np.arange(10.0), np.arange(10.0) ** 2
    td, yd = plot.decimate_minmax(t, y, 5)
    assert td is t and yd is y


def test_contact_spans_are_the_runs_of_contact_ticks():
    traj = synthetic()
    t = traj["t"]
    spans = plot.contact_spans(t, traj["contact"])
    assert spans == [(t[2_000], t[5_000]), (t[9_000], t[9_001]), (t[15_000], t[-1])]
    assert plot.contact_spans(t, np.zeros(len(t), bool)) == []


def test_plot_draws_the_four_panels_with_every_peak_and_the_contact_shaded():
    traj = synthetic()
    scene = load_scene("contact_wall")
    fig = plot.plot_run(traj, scene)
    axes = fig.axes
    assert len(axes) == 4
    for ax, (_, _, lines) in zip(axes, plot.PANELS, strict=True):
        assert ax.get_xlim() == (0.0, 20.0)
        drawn = {line.get_label(): line for line in ax.get_lines()}
        assert len(drawn) == len(lines)
        for col, label, _, _ in lines:
            y = drawn[label].get_ydata()
            assert len(y) < 2_000  # decimated for a 900-pixel-wide figure
            assert y.max() == traj[col].max() and y.min() == traj[col].min()
        shaded = [p.get_x() for p in ax.patches]
        widths = [p.get_width() for p in ax.patches]
        assert shaded == pytest.approx([2.0, 9.0, 15.0])
        assert widths == pytest.approx([3.0, 0.001, 5.0])
    assert "contact_wall: smc" in fig.get_suptitle()


def test_write_plot_is_deterministic_and_carries_no_software_tag(tmp_path):
    traj = synthetic()
    scene = load_scene("contact_wall")
    a = plot.write_plot(traj, scene, tmp_path / "a.png").read_bytes()
    b = plot.write_plot(traj, scene, tmp_path / "b.png").read_bytes()
    assert a == b
    assert a[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"Software" not in a and b"atplotlib" not in a
    from PIL import Image

    with Image.open(tmp_path / "a.png") as img:
        assert img.size == (900, 1080)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]  # no temp left


@pytest.fixture
def run_dir(tmp_path):
    d = tmp_path / "myrun"
    d.mkdir()
    synthetic(n=3_001).save(d / "trajectory.npz")
    scene = load_scene("contact_wall", ["sim.duration=3.001"])  # as many ticks as the run
    (d / "scene.toml").write_text(to_toml(scene), encoding="utf-8")
    return d


def test_cli_plot_writes_run_dir_plot_png_titled_after_the_folder(run_dir, capsys):
    assert cli.main(["plot", str(run_dir)]) == 0
    assert f"wrote {run_dir / 'plot.png'}" in capsys.readouterr().out
    traj, scene = Trajectory.load(run_dir / "trajectory.npz"), load_scene(run_dir / "scene.toml")
    expected = png_bytes(plot.plot_run(traj, scene, name="myrun"))
    assert (run_dir / "plot.png").read_bytes() == expected


def test_cli_plot_out(run_dir, tmp_path):
    out = tmp_path / "elsewhere.png"
    assert cli.main(["plot", str(run_dir), "--out", str(out)]) == 0
    assert out.is_file() and not (run_dir / "plot.png").exists()


@pytest.mark.parametrize("make, message", [
    (lambda d, tmp: ["plot", str(tmp / "nothing_here")], "no such run folder"),
    (lambda d, tmp: ["plot", str(d), "--out", str(tmp / "p.jpg")], "expected a .png"),
    (lambda d, tmp: ["plot", str(d), "--out", str(tmp / "no" / "p.png")], "does not exist"),
])
def test_cli_plot_bad_input_exits_2_and_writes_nothing(run_dir, tmp_path, capsys, make, message):
    before = sorted(tmp_path.rglob("*"))
    assert cli.main(make(run_dir, tmp_path)) == 2
    assert message in capsys.readouterr().err
    assert sorted(tmp_path.rglob("*")) == before
