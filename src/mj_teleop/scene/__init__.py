"""Scene files: TOML in, frozen dataclasses out, checked at load (STYLE.md §5).

    schema.py    the sections' dataclasses and ``Scene``
    read.py      load_scene, --set overrides, from_dict (files resolved once, here)
    values.py    a key's value coerced to its type
    validate.py  BOUNDS, LIMITS, whole ticks, memory, the [channel] and [human] keys
    files.py     the files a scene reads: resolved, hashed, the human trace read
    write.py     to_dict, to_toml: the resolved scene that reproduces the run
    blocks.py    a scene turned into the blocks' own parameters (the one place)
    analysis.py  a scene's section-4 analysis: its numbers, its map keys

A scene is a file format, not a currency: the blocks (plant, observers,
controllers, operator, channel, analysis) take their own numbers, which
``blocks`` makes from a scene.
"""

from __future__ import annotations

from mj_teleop.scene.files import file_sha256, load_trace, resolve_file
from mj_teleop.scene.read import (
    MAX_SCENE_BYTES,
    apply_override,
    from_dict,
    load_scene,
    read_toml,
    resolve_scene_path,
)
from mj_teleop.scene.schema import (
    ARM_KINDS,
    HUMAN_KINDS,
    PROFILES,
    SECTIONS,
    ArmsConfig,
    ChannelConfig,
    ControllerConfig,
    HumanConfig,
    NominalConfig,
    PlantConfig,
    Scene,
    SimConfig,
    WallConfig,
)
from mj_teleop.scene.validate import BOUNDS, LIMITS, SceneWarning, trajectory_bytes
from mj_teleop.scene.write import to_dict, to_toml, toml_value

__all__ = [
    "ARM_KINDS", "BOUNDS", "HUMAN_KINDS", "LIMITS", "MAX_SCENE_BYTES", "PROFILES", "SECTIONS",
    "ArmsConfig", "ChannelConfig", "ControllerConfig", "HumanConfig", "NominalConfig",
    "PlantConfig", "Scene",
    "SceneWarning", "SimConfig", "WallConfig", "apply_override", "file_sha256", "from_dict",
    "load_scene", "load_trace", "read_toml", "resolve_file", "resolve_scene_path", "to_dict",
    "to_toml", "toml_value", "trajectory_bytes",
]
