"""What the commands share: SCENE, --out, --set; the output folder's name; progress bars."""

from __future__ import annotations

import argparse
from pathlib import Path

from mj_teleop.errors import SceneError

DEFAULT_SCENE = "contact_wall"


def add_scene_arguments(p: argparse.ArgumentParser, out_suffix: str = "") -> None:
    """SCENE, --out and --set, shared by the subcommands that load a scene; the default
    output folder is ``runs/<scene name><out_suffix>`` (``output_dir``), and ``--out``'s
    help says so."""
    p.add_argument("scene", nargs="?", default=DEFAULT_SCENE,
                   help=f"a scene file, or the name of a shipped scene (default: {DEFAULT_SCENE})")
    p.add_argument("--out", default=None,
                   help=f"output folder (default: runs/<scene name>{out_suffix})")
    p.set_defaults(out_suffix=out_suffix)
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE",
                   help="override a scene value, e.g. --set channel.T1=0.3 (repeatable)")


def output_dir(args: argparse.Namespace, scene_name: str) -> Path:
    """``--out``, or ``runs/<scene name><suffix>``, the suffix the command's
    ``add_scene_arguments`` gave (its ``--out`` help names the same)."""
    if args.out is None:
        return Path("runs") / f"{scene_name}{getattr(args, 'out_suffix', '')}"
    if not str(args.out).strip():
        raise SceneError(f"--out {str(args.out)!r}: an empty path; give a folder name such as "
                         "runs/test")
    return Path(args.out)


def progress(args: argparse.Namespace, label: str):
    """A context manager giving a progress callback (or None), closed however the block ends."""
    from mj_teleop.progress import ProgressBar

    return ProgressBar.context(None if getattr(args, "quiet", False) else label)
