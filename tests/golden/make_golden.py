"""The golden baseline that ``tests/test_golden.py`` compares against, and the one command
that checks or regenerates it.

    python tests/golden/make_golden.py          # compare this build with the golden
    python tests/golden/make_golden.py --write  # regenerate it (an intended change)

A golden is every trajectory column (and per-packet array) of a few seconds of
each case below: ``golden.json`` records the *build* it was made on (mujoco,
numpy, scipy, Python, platform) and the SHA-256 of every array, whole;
``trajectories.npz`` keeps the arrays themselves, the columns at every
``STRIDE``-th kept tick (the per-packet arrays whole), for the comparison on
other builds (600 KB instead of 6 MB: a change in the loop moves every later
tick, so the samples see it).  ``analysis.npz`` holds the hybrid matrices of the shipped scenes on a
frequency grid.

How a run is compared with its golden (``compare``):

* on the build the golden was made on (same mujoco, numpy and machine), bit
  for bit: every array's SHA-256;
* on any other build, at the saved samples, each float array within
  ``TOLERANCE`` of its scale (max |Δ| <= TOLERANCE * max |golden|; an
  all-zero golden array must stay exactly zero) and every boolean or integer
  array exactly.  The failure names
  both builds, the worst array and its relative difference.

``TOLERANCE`` = 1e-9 is measured, not chosen to pass: between mujoco 4.0.0 +
numpy 2.0.2 and mujoco 4.1.0 + numpy 2.4.6, the two builds CI tests, the
largest difference over every array of every case is ``MEASURED_ACROSS_BUILDS``
of its scale (3 s runs), five orders of magnitude below it; while a change of
any physical parameter by 1e-7 of its value moves the columns by ~1e-7 of their
scale, and a change of one equation's term far more (``tests/test_golden.py``
checks that the comparison catches such a change).

``--write`` is for an intended change of numbers only: it prints, per case,
what moved and by how much, so the commit that rewrites the golden says so.
Never rewrite it to make a failing refactor pass.  History: the nine cases of
the first baseline (``contact_wall``, ``free_motion``, ``paper_table2`` and the
``contact_wall[kind,T1]`` grid) were hashed before the controller-interface
redesign, and the two ``wave[...]`` cases before wave's options existed; on
mujoco 4.0.0 + numpy 2.0.2 today's code still reproduces those hashes bit for
bit, and the arrays saved here (mujoco 4.1.0) are within
``MEASURED_ACROSS_BUILDS`` of them.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SCENES = HERE.parent.parent / "scenes"
MANIFEST = HERE / "golden.json"
ARRAYS = HERE / "trajectories.npz"
DURATION = 3.0
SWEEP = [(kind, T1) for kind in ("smc", "pd") for T1 in (0.05, 0.1, 0.2)]
W = np.logspace(-3, 3, 61)
#: The shipped scenes when the first baseline was made (their hybrid matrices).
SCENE_NAMES = ("contact_wall", "free_motion", "paper_table2")
#: The saved samples of a column: every STRIDE-th kept tick.
STRIDE = 10
#: Relative to each array's scale; see the module docstring.
TOLERANCE = 1e-9
#: The largest difference between the two tested builds, over every array of every case.
MEASURED_ACROSS_BUILDS = 3e-14

#: Cases beyond the first baseline, recorded on 7a76e08 (before the engine-builds
#: issue touched any code): every architecture and option, the network channel, the
#: held control tick, the operator profiles and log_every.
MORE_CASES: dict[str, tuple[str, list[str]]] = {
    "wave[damper]": ("contact_wall", ["controller.kind=wave"]),
    "wave[damper,b=2,fc=20]": ("contact_wall", ["controller.kind=wave", "controller.b=2",
                                                "controller.filter_cutoff=20"]),
    "wave[pd,observer]": ("contact_wall", ["controller.kind=wave", "controller.local=pd",
                                           "controller.master_local=pd",
                                           "controller.force=observer",
                                           "controller.filter_cutoff=20"]),
    "four_channel": ("contact_wall", ["controller.kind=four_channel"]),
    "tdpa[pd]": ("contact_wall", ["controller.kind=tdpa"]),
    "tdpa[smc,bound]": ("contact_wall", ["controller.kind=tdpa", "controller.base=smc",
                                         "controller.mode=bound"]),
    "contact_wall_jitter": ("contact_wall_jitter", []),
    "contact_wall_jitter[tdpa,wave,bound]": ("contact_wall_jitter", [
        "controller.kind=tdpa", "controller.base=wave", "controller.mode=bound"]),
    "contact_wall_trace": ("contact_wall_trace", []),
    "contact_wall[control_dt=0.005]": ("contact_wall", ["sim.control_dt=0.005"]),
    "contact_wall[log_every=7]": ("contact_wall", ["sim.log_every=7"]),
    "contact_wall[impedance,multisine]": ("contact_wall", [
        "human.kind=impedance", "human.K_h=1", "human.B_h=0.05", "human.profile=multisine",
        "human.amplitude=0.1", "human.frequencies=[0.3, 0.7, 1.9]", "sim.seed=3"]),
    "free_motion[chirp]": ("free_motion", ["human.profile=chirp", "human.amplitude=0.05",
                                           "human.f0=0.1", "human.f1=5", "human.t1=3"]),
}


def cases() -> dict[str, tuple[str, list[str]]]:
    """Case name -> (scene path, overrides)."""
    out = {}
    for name in SCENE_NAMES:
        out[name] = (str(SCENES / f"{name}.toml"), [f"sim.duration={DURATION}"])
    for kind, T1 in SWEEP:
        out[f"contact_wall[{kind},T1={T1}]"] = (
            str(SCENES / "contact_wall.toml"),
            [f"sim.duration={DURATION}", f"controller.kind=\"{kind}\"", f"channel.T1={T1}"])
    for name, (scene, overrides) in MORE_CASES.items():
        out[name] = (str(SCENES / f"{scene}.toml"), [f"sim.duration={DURATION}", *overrides])
    return out


def build() -> dict[str, str]:
    """The versions whose numerics reach a trajectory, and the platform."""
    import platform

    import mujoco
    import scipy

    return {"mujoco": mujoco.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "python": platform.python_version(), "machine": platform.machine(),
            "system": platform.system()}


def same_build(a: dict[str, str], b: dict[str, str]) -> bool:
    """Bit-for-bit comparable: the same mujoco, numpy and machine."""
    return all(a.get(k) == b.get(k) for k in ("mujoco", "numpy", "machine", "system"))


def describe(b: dict[str, str]) -> str:
    return f"mujoco {b['mujoco']} + numpy {b['numpy']} ({b['machine']})"


def run_case(case: str) -> dict[str, np.ndarray]:
    """Every column and per-packet array of one case's run."""
    import mj_teleop as mt

    scene_path, overrides = cases()[case]
    traj = mt.run(mt.load_scene(scene_path, overrides))
    arrays = {c: np.ascontiguousarray(traj[c]) for c in traj.columns}
    arrays.update({f"packets.{k}": np.ascontiguousarray(v) for k, v in traj.packets.items()})
    return arrays


def samples(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """What ``trajectories.npz`` keeps of a run: columns every ``STRIDE``-th tick."""
    return {name: a if name.startswith("packets.") else a[::STRIDE]
            for name, a in arrays.items()}


def sha256(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def relative_difference(got: np.ndarray, want: np.ndarray) -> float:
    """max |got - want| / max |want| for floats (inf where an exact array differs)."""
    if got.shape != want.shape or got.dtype != want.dtype:
        return np.inf
    if want.dtype.kind != "f":
        return 0.0 if np.array_equal(got, want) else np.inf
    if not np.all(np.isfinite(got)):
        return np.inf
    diff = float(np.max(np.abs(got - want), initial=0.0))
    scale = float(np.max(np.abs(want), initial=0.0))
    if scale == 0.0:
        return 0.0 if diff == 0.0 else np.inf
    return diff / scale


def compare(case: str, got: dict[str, np.ndarray], manifest: dict, saved,
            here: dict[str, str] | None = None) -> str | None:
    """``None`` if ``got`` matches the golden of ``case`` (module docstring), else why not.

    ``here``: the build ``got`` was made on (default: this one)."""
    recorded, here = manifest["build"], here or build()
    entry = manifest["cases"][case]
    sampled = samples(got)
    missing = sorted(set(entry) ^ set(got))
    if missing:
        return f"{case}: arrays added or removed: {missing}"
    if same_build(recorded, here):
        changed = [name for name in entry if sha256(got[name]) != entry[name]["sha256"]]
        if changed:
            worst = max(changed, key=lambda n: relative_difference(sampled[n],
                                                                   saved[f"{case}/{n}"]))
            rel = relative_difference(sampled[worst], saved[f"{case}/{worst}"])
            return (f"{case}: on the build the golden was made on ({describe(here)}), "
                    f"arrays changed bit for bit: {changed}; the worst, {worst}, by {rel:.3g} "
                    "of its scale")
        return None
    rel = {name: relative_difference(sampled[name], saved[f"{case}/{name}"])
           for name in entry}
    worst = max(rel, key=rel.get)
    if rel[worst] > manifest["tolerance"]:
        return (f"{case}: golden made on {describe(recorded)}, run on {describe(here)}: "
                f"{worst} differs by {rel[worst]:.3g} of its scale (tolerance "
                f"{manifest['tolerance']:g}; {sum(r > manifest['tolerance'] for r in rel.values())}"
                " arrays beyond it)")
    return None


def load() -> tuple[dict, dict[str, np.ndarray]]:
    manifest = json.loads(MANIFEST.read_text())
    with np.load(ARRAYS) as z:
        saved = {k: z[k] for k in z.files}
    return manifest, saved


def analysis_arrays() -> dict[str, np.ndarray]:
    from mj_teleop.analysis import hybrid_matrix
    from mj_teleop.scene import load_scene
    from mj_teleop.scene.blocks import twoport_params

    arrays = {"w": W}
    for name in SCENE_NAMES:
        scene = load_scene(SCENES / f"{name}.toml")
        for model in ("smc", "pd", "smc_boundary"):
            arrays[f"{name}:{model}"] = hybrid_matrix(1j * W, twoport_params(scene),
                                                           model)
    return arrays


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--write", action="store_true",
                   help="regenerate the golden on this build (an intended change only)")
    args = p.parse_args(argv)
    old = load() if MANIFEST.exists() and ARRAYS.exists() else None
    runs = {case: run_case(case) for case in cases()}
    differ = 0
    for case, got in runs.items():
        if old is None or case not in old[0]["cases"]:
            print(f"{case}: new")
            continue
        why = compare(case, got, *old)
        sampled = samples(got)
        rel = max(relative_difference(sampled[n], old[1][f"{case}/{n}"]) if f"{case}/{n}"
                  in old[1] else np.inf for n in got)
        status = "identical" if rel == 0.0 else f"max relative difference {rel:.3g}"
        print(f"{case}: {status}" + (f"  FAILS: {why}" if why else ""))
        differ += why is not None
    if old is not None:
        for case in sorted(set(old[0]["cases"]) - set(runs)):
            print(f"{case}: removed")
    if not args.write:
        print(f"{differ} of {len(runs)} cases fail against the golden "
              f"({describe(old[0]['build']) if old else 'none'}) on {describe(build())}")
        return 1 if differ else 0
    manifest = {"build": build(), "tolerance": TOLERANCE, "cases": {
        case: {name: {"sha256": sha256(a)} for name, a in got.items()}
        for case, got in runs.items()}}
    np.savez_compressed(ARRAYS, **{f"{case}/{name}": a for case, got in runs.items()
                                   for name, a in samples(got).items()})
    MANIFEST.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    np.savez(HERE / "analysis.npz", **analysis_arrays())
    print(f"wrote {MANIFEST.name}, {ARRAYS.name}, analysis.npz on {describe(build())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
