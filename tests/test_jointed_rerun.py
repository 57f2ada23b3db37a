"""The rerun recording of arms with many joints (recording_jointed.py): the file verifies,
holds every entity it lists, every joint's signal exactly, and the arms where MuJoCo puts
them.

Read back with rerun's own chunk reader (``rerun.chunk.RrdReader``) and CLI (``rerun rrd
verify``, run with its analytics off in a private config folder).  The checks against
something independent: each body's pose, composed from the logged transforms of its
entity path as the viewer composes them, is MuJoCo's ``xpos``/``xquat`` with a fresh
plant put at the tick's pose (the ghosts' at x_s^T, x_m^T); every body is in exactly one
place, the one its name says; the geoms and colours are those ``mjv_updateScene`` gives
the video; the wall's arrow starts on the plate's face, which slides by wall_x along the
wall's normal.  One CLI run of planar2_wall (0.5 s, the plate moved to meet the slave at
once, as in test_jointed_outputs.py) is shared.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import SCENES_DIR, console_script, run_cli
from rrd_reader import Recording

from mj_teleop import recording
from mj_teleop import recording_jointed as rj
from mj_teleop.scene import load_scene
from mj_teleop.simulate_jointed import arm_plant
from mj_teleop.trajectory import AXES, Trajectory

pytest.importorskip("rerun")
RERUN = console_script("rerun")
SCENE = str(SCENES_DIR / "planar2_wall.toml")
SHORT = ["sim.duration=0.5", "arms.wall_position=[0.36, 0.0, 0.1]", "human.t_start=0.0"]
TIMELINE = recording.TIMELINE


def overrides(items: list[str]) -> list[str]:
    return [a for s in items for a in ("--set", s)]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """``mj-teleop run planar2_wall --rrd`` for 0.5 s."""
    out = tmp_path_factory.mktemp("jointed_rrd") / "run"
    code, _, stderr = run_cli(["run", SCENE, "--rrd", "--no-plot", "-q", "--out", str(out),
                               *overrides(SHORT)])
    assert code == 0, stderr
    return out


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE, SHORT)


@pytest.fixture(scope="module")
def traj(run_dir) -> Trajectory:
    return Trajectory.load(run_dir / "trajectory.npz")


@pytest.fixture(scope="module")
def rec(run_dir) -> Recording:
    return Recording(run_dir / "run.rrd")


def test_run_rrd_writes_the_recording_of_a_jointed_scene(run_dir):
    assert sorted(p.name for p in run_dir.iterdir()) == ["metrics.json", "run.rrd",
                                                        "scene.toml", "status.json",
                                                        "trajectory.npz"]
    status = json.loads((run_dir / "status.json").read_text(encoding="utf-8"))
    assert "run.rrd" in status["files"]


@pytest.mark.skipif(RERUN is None, reason="the rerun CLI (rerun-sdk) is not installed")
def test_the_recording_verifies(run_dir, rerun_env):
    r = subprocess.run([RERUN, "rrd", "verify", str(run_dir / "run.rrd")], env=rerun_env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_the_file_holds_exactly_the_listed_entities(rec, scene):
    want = recording.entity_paths(scene=scene)
    assert len(want) == len(set(want))
    assert rec.entities() == {"/" + p for p in want}
    # 2 joints x 20 per-joint columns, 4 Cartesian columns x 3 axes, 7 one-a-tick ones
    assert sum(p.startswith("signals/") for p in want) == 2 * 20 + 4 * 3 + 7
    assert recording.entity_paths() == recording.entity_paths(
        scene=load_scene("contact_wall"))  # the single-link pair's list, unchanged
    world = sorted(p for p in want if p.startswith("world"))
    assert world == sorted([
        "world", "world/master", "world/slave", "world/wall_mount", "world/wall_mount/plate",
        "world/wall_mount/plate/wall_plate", "world/operator_force", "world/contact_force",
        *(f"world/{side}/link/{side}_base" for side in ("master", "slave")),
        *(f"world/{side}/{part}/{side}_link{i}{geom}" for side in ("master", "slave")
          for part in ("link", "ghost") for i in (1, 2) for geom in ("", f"/{side}_link{i}_geom"))])


def _places(rec: Recording, model: mujoco.MjModel) -> dict[str, list[str]]:
    """Each body's name -> the entities of the recording that are that body: an arm's
    link or ``world/fixed/<body>`` by its name, the plate's two by theirs."""
    found = {model.body(b).name: [] for b in range(1, model.nbody)}
    for entity in rec.entities():
        parts = entity.strip("/").split("/")
        if entity in ("/world/wall_mount", "/world/wall_mount/plate"):
            found[{"wall_mount": "wall_mount", "plate": "wall"}[parts[-1]]].append(entity)
        elif (parts[1:3] in (["master", "link"], ["slave", "link"]) and len(parts) == 4
              or parts[1:2] == ["fixed"] and len(parts) == 3):
            found[parts[-1]].append(entity)
    return found


def test_every_body_is_in_exactly_one_place_its_arms(rec, scene):
    plant = arm_plant(scene)
    m = plant.model
    found = _places(rec, m)
    assert all(len(e) == 1 for e in found.values()), found
    for name, (entity,) in found.items():  # planar2 names its bodies by their arm
        side = name.split("_")[0]
        want = (f"/world/{side}/link/{name}" if side in ("master", "slave")
                else "/world/wall_mount" if name == "wall_mount" else "/world/wall_mount/plate")
        assert entity == want
    assert rj.WorldLayout.of(plant).places == ("", *("master",) * 3, *("slave",) * 3,
                                              "wall_mount", "wall_mount")


def _pair_on_a_stand(folder: Path) -> Path:
    """planar2's arms (its own wall and contact pair removed) mounted on one stand, and a
    table: two bodies of neither arm, fixed to the world."""
    import re

    text = (SCENES_DIR.parent / "models" / "planar2.xml").read_text(encoding="utf-8")
    text = re.sub(r'\s*<body name="wall".*?</body>', "", text, count=1, flags=re.S)
    text = re.sub(r"\s*<contact>.*?</contact>", "", text, count=1, flags=re.S)
    text = text.replace('<body name="master_base"', '<body name="stand" pos="0 0 -0.05">'
                        '<geom name="stand_geom" type="box" size="0.5 0.05 0.02"/>'
                        '<body name="master_base"')
    text = text.replace("</worldbody>", '</body><body name="table" pos="0 0 -0.3">'
                        '<geom name="table_top" type="box" size="0.6 0.3 0.01"/></body>'
                        "</worldbody>")
    path = folder / "stand.xml"
    path.write_text(text, encoding="utf-8")
    return path


def test_bodies_of_neither_arm_are_fixed_and_recorded(tmp_path):
    items = [*SHORT[1:], "sim.duration=0.02", 'arms.model="mjcf"',
             f'arms.file="{_pair_on_a_stand(tmp_path)}"', 'arms.master_joints="master_"',
             'arms.slave_joints="slave_"', 'arms.master_tip="master_tip"',
             'arms.slave_tip="slave_tip"', "arms.q0=[0.6, 0.6]"]
    scene = load_scene(SCENE, items)
    layout = rj.WorldLayout.of(arm_plant(scene))
    names = [layout.model.body(b).name for b in range(layout.model.nbody)]
    assert [names[b] for b in layout.bodies("fixed")] == ["stand", "table"]
    assert [names[b] for b in layout.bodies("master")] == [
        "master_base", "master_link1", "master_link2"]
    assert sorted(b for p in rj.PLACES for b in layout.bodies(p)) == list(
        range(1, layout.model.nbody))
    out = tmp_path / "run"
    code, _, stderr = run_cli(["run", SCENE, "--rrd", "--no-plot", "-q", "--out", str(out),
                               *overrides(items)])
    assert code == 0, stderr
    stand = Recording(out / "run.rrd")
    assert stand.entities() == {"/" + p for p in recording.entity_paths(scene=scene)}
    assert {"/world/fixed/stand", "/world/fixed/table/table_top"} <= stand.entities()
    found = _places(stand, layout.model)
    assert all(len(e) == 1 for e in found.values()), found


def test_every_signal_reads_back_as_its_column_at_every_tick(rec, traj):
    ns = np.round(traj.t * 1e9).astype(np.int64)
    for c in rj.PER_JOINT:
        for i in range(traj.joints):
            times, values = rec.series(rj.joint_path(c, i))
            np.testing.assert_array_equal(times, ns)
            np.testing.assert_array_equal(values, traj[c][:, i], err_msg=f"{c} j{i}")
    for c in rj.CARTESIAN:
        for a, axis in enumerate(AXES):
            np.testing.assert_array_equal(rec.series(rj.axis_path(c, axis))[1], traj[c][:, a])
    for c in ("wall_x", "contact", "channel_energy", "delay_m2s", "fresh_s2m"):
        np.testing.assert_array_equal(rec.series(recording.signal_path(c))[1],
                                      np.asarray(traj[c], dtype=np.float64), err_msg=c)
    assert rj.joint_path("f_e_hat", 1) == "signals/force/f_e_hat/j1"
    _, names = rec.rows("signals/force/f_e_hat/j1", "SeriesLines:names")
    assert names == [["f_e_hat j1"]]


def _pose(rec: Recording, entity: str, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The logged translation and rotation (x, y, z, w) of ``entity`` at tick k (or static)."""
    out = []
    for component in ("Transform3D:translation", "Transform3D:quaternion"):
        times, values = rec.rows(entity, component)
        out.append(np.asarray(values[0 if times is None else k][0], dtype=np.float32))
    return out[0], out[1]


def _quat_matrix(xyzw: np.ndarray) -> np.ndarray:
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.asarray(xyzw, dtype=float)[[3, 0, 1, 2]])
    return out.reshape(3, 3)


def _world(rec: Recording, entity: str, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Where the viewer puts ``entity`` at tick k: the transforms logged on its path, from
    ``world`` down, composed (position, rotation matrix); an entity without one is the
    identity."""
    pos, rot = np.zeros(3), np.eye(3)
    parts = entity.split("/")
    for i in range(1, len(parts) + 1):
        prefix = "/".join(parts[:i])
        if "Transform3D:translation" in rec.data["/" + prefix]:
            t, q = _pose(rec, prefix, k)
            pos, rot = pos + rot @ t, rot @ _quat_matrix(q)
    return pos, rot


def _mujoco_at(scene, traj: Trajectory, k: int, ghost: bool = False):
    """A fresh plant put at tick k's joints and plate (MuJoCo's own forward kinematics);
    ``ghost``: at the delayed joints, the master at x_s^T and the slave at x_m^T."""
    plant = arm_plant(scene)
    x_m, x_s = (traj.x_s_T[k], traj.x_m_T[k]) if ghost else (traj.x_m[k], traj.x_s[k])
    plant.set_pose(x_m, x_s, float(traj.wall_x[k]))
    return plant


@pytest.mark.parametrize("frac", [0.0, 0.6, 1.0])
def test_each_bodys_logged_pose_is_mujocos_at_that_tick(rec, scene, traj, frac):
    k = int(frac * (len(traj) - 1))
    plant = _mujoco_at(scene, traj, k)
    m, d = plant.model, plant.data
    layout = rj.WorldLayout.of(plant)
    moved = 0
    for b in range(1, m.nbody):
        entity = layout.body_path(b)
        pos, rot = _world(rec, entity, k)
        np.testing.assert_allclose(pos, d.xpos[b], rtol=0, atol=1e-6, err_msg=entity)
        np.testing.assert_allclose(rot, d.xmat[b].reshape(3, 3), rtol=0, atol=1e-6)
        if layout.frame(b) == 0:  # in the world's frame: MuJoCo's own numbers, as logged
            translation, xyzw = _pose(rec, entity, k)
            np.testing.assert_array_equal(translation, d.xpos[b].astype(np.float32))
            np.testing.assert_array_equal(xyzw, d.xquat[b][[1, 2, 3, 0]].astype(np.float32))
        moved += "Transform3D:translation" in rec.data["/" + entity] and \
            rec.rows(entity, "Transform3D:translation")[0] is not None
    assert moved == 5  # four links and the plate
    # ... and the slave's tip, which the run logged from MuJoCo's site, is there too.
    np.testing.assert_allclose(plant.tips()[1], traj.tip_s[k], rtol=0, atol=1e-12)


def test_the_plate_slides_by_wall_x_along_the_normal(rec, scene, traj):
    normal = np.asarray(scene.arms.wall_normal, dtype=float)
    normal /= np.linalg.norm(normal)
    assert np.ptp(traj.wall_x) > 1e-4  # the slave pushes the plate
    assert rec.rows("world/wall_mount", "Transform3D:translation")[0] is None  # static
    mount, axes = _world(rec, "world/wall_mount", 0)
    np.testing.assert_allclose(axes[:, 0], normal, rtol=0, atol=1e-6)  # its x: the normal
    for k in (0, len(traj) // 2, len(traj) - 1):
        slide, xyzw = _pose(rec, "world/wall_mount/plate", k)  # in the mount's frame
        np.testing.assert_allclose(slide, [traj.wall_x[k], 0.0, 0.0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(np.abs(xyzw), [0.0, 0.0, 0.0, 1.0], rtol=0, atol=1e-6)
        plate, _ = _world(rec, "world/wall_mount/plate", k)
        np.testing.assert_allclose(plate - mount, traj.wall_x[k] * normal, rtol=0, atol=1e-6)


@pytest.mark.parametrize("frac", [0.0, 0.6, 1.0])
def test_the_ghosts_are_the_arms_at_the_joints_each_side_receives(rec, scene, traj, frac):
    k = int(frac * (len(traj) - 1))
    assert np.abs(traj.x_m_T[k] - traj.x_m[k]).max() > 1e-4 or frac == 0.0
    plant = _mujoco_at(scene, traj, k, ghost=True)
    m, d = plant.model, plant.data
    ghosts = {e for e in rec.entities() if "/ghost/" in e and e.count("/") == 4}
    want = {f"/world/{side}/ghost/{side}_link{i}" for side in ("master", "slave")
            for i in (1, 2)}
    assert ghosts == want  # the links the joints move (the bases stay with the arms)
    for entity in sorted(ghosts):
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, entity.split("/")[-1])
        pos, rot = _world(rec, entity[1:], k)
        np.testing.assert_allclose(pos, d.xpos[b], rtol=0, atol=1e-6, err_msg=entity)
        np.testing.assert_allclose(rot, d.xmat[b].reshape(3, 3), rtol=0, atol=1e-6)


def _check_geoms_are_what_the_video_draws(rec: Recording, scene, traj: Trajectory) -> int:
    """The logged geoms are the geoms ``mjv_updateScene`` draws (default options), in its
    colours, and each, placed by its body's logged pose and its own, sits where MuJoCo
    puts it (``geom_xpos``); returns how many."""
    k = len(traj) - 1
    plant = _mujoco_at(scene, traj, k)
    m, d = plant.model, plant.data
    mjv = mujoco.MjvScene(m, maxgeom=m.ngeom + 16)
    mujoco.mjv_updateScene(m, d, mujoco.MjvOption(), None, mujoco.MjvCamera(),
                           int(mujoco.mjtCatBit.mjCAT_ALL.value), mjv)
    drawn = {int(g.objid): np.round(255 * np.asarray(g.rgba, dtype=float)).astype(int)
             for g in mjv.geoms[:mjv.ngeom] if g.objtype == mujoco.mjtObj.mjOBJ_GEOM}
    assert sorted(drawn) == rj.drawn_geoms(m)
    layout = rj.WorldLayout.of(plant)
    ghost = _mujoco_at(scene, traj, k, ghost=True).data
    shapes = ("Mesh3D:albedo_factor", "Boxes3D:colors", "Capsules3D:colors")
    ghosts = 0
    for g, rgba in drawn.items():
        body = int(m.geom_bodyid[g])
        for data, is_ghost in ((d, False), (ghost, True)):
            if is_ghost and body not in layout.ghost_bodies(layout.places[body]):
                continue
            entity = layout.geom_path(g, is_ghost)
            found = [c for c in shapes if c in rec.data["/" + entity]]
            assert len(found) == 1, entity
            colour = rec.rows(entity, found[0])[1][0]
            packed = colour if isinstance(colour, int) else colour[0]
            other = (217, 102, 38) if layout.places[body] == "master" else (51, 115, 204)
            want = [*other, 90] if is_ghost else list(rgba)  # the other arm's colour
            assert [(packed >> s) & 0xFF for s in (24, 16, 8, 0)] == want, entity
            pos, rot = _world(rec, entity, k)
            np.testing.assert_allclose(pos, data.geom_xpos[g], rtol=0, atol=1e-6,
                                       err_msg=entity)
            np.testing.assert_allclose(rot, data.geom_xmat[g].reshape(3, 3), rtol=0, atol=1e-6)
            ghosts += is_ghost
    assert 0 < ghosts < len(drawn)
    return len(drawn)


def test_the_geoms_are_the_videos_and_sit_where_mujoco_puts_them(rec, scene, traj):
    assert _check_geoms_are_what_the_video_draws(rec, scene, traj) == 5  # 4 links, the plate


def test_the_force_arrows_are_the_tip_forces(rec, traj):
    from mj_teleop.render.jointed import ARROW_M_PER_N

    times, vectors = rec.rows("world/operator_force", "Arrows3D:vectors")
    assert len(times) == len(traj)
    f32 = np.float32
    np.testing.assert_array_equal(np.array([v[0] for v in vectors], dtype=f32),
                                  (ARROW_M_PER_N * traj.f_tip_h).astype(f32))
    origins = rec.rows("world/operator_force", "Arrows3D:origins")[1]
    np.testing.assert_array_equal(np.array([o[0] for o in origins], dtype=f32),
                                  traj.tip_m.astype(f32))
    vectors = np.array([v[0] for v in rec.rows("world/contact_force", "Arrows3D:vectors")[1]])
    origins = np.array([o[0] for o in rec.rows("world/contact_force", "Arrows3D:origins")[1]])
    c = traj.contact
    assert 0.3 < c.mean() < 1.0
    np.testing.assert_array_equal(vectors[c], (-ARROW_M_PER_N * traj.f_tip_e[c]).astype(f32))
    assert not vectors[~c].any()


def test_the_wall_arrow_starts_on_the_plates_face(rec, scene, traj):
    normal = np.asarray(scene.arms.wall_normal, dtype=float)
    normal /= np.linalg.norm(normal)
    face = np.asarray(scene.arms.wall_position, dtype=float)
    origins = np.array([o[0] for o in rec.rows("world/contact_force", "Arrows3D:origins")[1]])
    c = traj.contact
    # the contact point is midway through the (sub-millimetre) penetration
    depth = (origins[c] - face) @ normal - traj.wall_x[c]
    assert np.abs(depth).max() < 1e-3
    # out of contact it is the slave's tip
    np.testing.assert_allclose(origins[~c], traj.tip_s[~c], rtol=0, atol=1e-6)


def test_a_recording_is_the_same_twice_and_written_atomically(scene, traj, tmp_path,
                                                              monkeypatch):
    a = recording.write_rrd(traj, scene, tmp_path / "a.rrd")
    b = recording.write_rrd(traj, scene, tmp_path / "b.rrd")
    assert Recording(a).exact() == Recording(b).exact()

    def broken(*args):
        raise RuntimeError("half way")

    monkeypatch.setattr(rj, "log_world", broken)
    with pytest.raises(RuntimeError, match="half way"):
        recording.write_rrd(traj, scene, tmp_path / "c.rrd")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.rrd", "b.rrd"]  # no temp left


def test_render_of_the_saved_run_writes_the_same_recording(run_dir, tmp_path):
    out = tmp_path / "r.rrd"
    code, stdout, stderr = run_cli(["render", str(run_dir), "--rrd", str(out)])
    assert code == 0, stderr
    assert f"wrote {out}" in stdout
    again, first = Recording(out).exact(), Recording(run_dir / "run.rrd").exact()
    # the scene's caption too: the run folder keeps the scene's name (issue 30)
    assert "# Scene `planar2_wall`" in str(again[("/scene", "TextDocument:text")])
    assert again == first


@pytest.mark.slow
def test_an_openarm_recording_holds_both_arms_where_mujoco_puts_them(tmp_path):
    pytest.importorskip("openarm_mujoco.v2")
    items = ["sim.duration=0.2", "human.t_start=0.0", "human.rise=0.05"]
    out = tmp_path / "oa"
    code, _, stderr = run_cli(["run", "openarm_table", "--rrd", "--no-plot", "-q",
                               "--out", str(out), *overrides(items)])
    assert code == 0, stderr
    scene = load_scene("openarm_table", items)
    traj = Trajectory.load(out / "trajectory.npz")
    rec = Recording(out / "run.rrd")
    assert rec.entities() == {"/" + p for p in recording.entity_paths(scene=scene)}
    np.testing.assert_array_equal(rec.series("signals/position/x_s/j6")[1], traj.x_s[:, 6])
    k = len(traj) - 1
    plant = _mujoco_at(scene, traj, k)
    m, d = plant.model, plant.data
    layout = rj.WorldLayout.of(plant)
    assert [len(layout.bodies(p)) for p in rj.PLACES] == [10, 10, 2, 0]
    found = _places(rec, m)
    assert all(len(e) == 1 for e in found.values()), found
    for b in range(1, m.nbody):  # the master is OpenArm's left arm, the slave its right
        name = m.body(b).name
        side = ("master" if name.startswith("openarm_left_") else
                "slave" if name.startswith("openarm_right_") else "wall_mount")
        assert layout.places[b] == side, name
        pos, _ = _world(rec, layout.body_path(b), k)
        np.testing.assert_allclose(pos, d.xpos[b], rtol=0, atol=1e-6)
    ghost = _mujoco_at(scene, traj, k, ghost=True).data
    for side in ("master", "slave"):
        for b in layout.ghost_bodies(side):
            pos, _ = _world(rec, layout.body_path(b, ghost=True), k)
            np.testing.assert_allclose(pos, ghost.xpos[b], rtol=0, atol=1e-6)
    assert _check_geoms_are_what_the_video_draws(rec, scene, traj) == 59  # 58 meshes, plate


def _views(container) -> list[tuple]:
    """A blueprint container's views in order, each (where: the kinds of the containers
    it is in, its class, name, origin, contents)."""
    out = []
    for item in container.contents:
        if hasattr(item, "kind"):
            out += [((str(item.kind), *where), *rest) for where, *rest in _views(item)]
        else:
            out.append(((), type(item).__name__, item.name, item.origin, item.contents))
    return out


def _columns(blueprint) -> list[tuple]:
    """``_views`` of a blueprint, each view's place led by the column it is in."""
    return [((column, *where), *rest)
            for column, item in enumerate(blueprint.root_container.contents)
            for where, *rest in _views(item)]


@pytest.mark.parametrize("video", [False, True])
def test_the_blueprint_has_the_single_link_pairs_views_in_their_places(video):
    single = _columns(recording.blueprint(video))
    jointed = _columns(rj.blueprint(video))
    names = ["arms", *["video"] * video, "position tracking", "force reflection",
             "force estimation", "velocity", "control", "sliding variables", "wall",
             "channel", "channel energy", "scene"]
    assert [v[2] for v in single] == names
    # the same views in the same places, and the extras after the shared ones
    plots = names.index("force estimation") + 1
    assert [v[2] for v in jointed] == [*names[:plots], "tip forces", *names[plots:],
                                       "compensation", "tips"]
    assert [v[0] for v in jointed[plots:plots + 2]] == [v[0] for v in single[plots - 1:plots + 1]]
    assert jointed[plots][3] == "signals/tip_force"
    assert [v[3] for v in jointed[-2:]] == ["signals/compensation", "signals/tip_position"]
    assert jointed[-1][0] == single[-1][0]  # among the tabs
    shared = jointed[:plots] + jointed[plots + 1:-2]
    for (where, kind, name, origin, contents), (w2, k2, n2, o2, c2) in zip(single, shared,
                                                                          strict=True):
        assert (where, kind, name, origin) == (w2, k2, n2, o2)
        if name in ("position tracking", "force reflection", "force estimation"):
            assert c2 == [f"{c}/**" for c in contents], name  # a line a joint
        else:
            assert c2 == contents, name
