"""Writing a scene: the fully resolved TOML whose loading reproduces the run."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from mj_teleop.scene.schema import MJCF_KEYS, SECTIONS, Scene

__all__ = ["to_dict", "to_toml", "toml_value"]


def to_dict(scene: Scene, captured: Mapping[str, tuple[str, str]] | None = None
            ) -> dict[str, Any]:
    """The scene as nested plain data (what ``from_dict`` accepts).

    Args:
      captured: for keys of ``Scene.outside_files`` (``human.file``,
        ``channel.trace.m2s``, ...), ``(name, sha256)`` to write instead of the
        file's resolved path, with its SHA-256 (a run folder holds a copy of each
        file under ``name``).
    """
    captured = captured or {}
    out: dict[str, Any] = {}
    for sec in SECTIONS:
        if sec == "arms" and not scene.arms.jointed:
            continue  # the single-link pair: the file (and its bytes) as before [arms]
        d = dataclasses.asdict(getattr(scene, sec))
        if sec == "controller":
            if d.get("nominal") is None:
                d.pop("nominal")
            options = d.pop("options") or {}
            base_options = options.pop("base_options", None)  # a layer's base (tdpa)
            d.update(options)
            d.update(base_options or {})
        if sec == "human":
            d["frequencies"] = list(d["frequencies"])
            if "human.file" in captured:
                d["file"], d["file_sha256"] = captured["human.file"]
            if not d["file_sha256"]:
                d.pop("file_sha256")
        if sec == "channel":
            d["trace"], d["trace_sha256"] = _channel_traces(scene, captured)
            d = {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}
            if not d["trace_sha256"]:
                d.pop("trace_sha256")
        if sec == "arms":
            d = _arms(d, scene.arms.model, captured)
        out[sec] = d
    return out

def _arms(d: dict[str, Any], model: str, captured: Mapping[str, tuple[str, str]]
          ) -> dict[str, Any]:
    """``[arms]``: a shipped pair's keys as before ``MJCF_KEYS`` were (and
    ``computed_torque`` only when on); a user's MJCF pair
    with its file keys first, each file's captured copy (if any) in place of it, and no
    key of the file form not used (nor an empty SHA-256)."""
    if not d.get("computed_torque", True):  # off: the file's bytes as before the key
        d.pop("computed_torque")
    if model != "mjcf":
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()
                if k not in MJCF_KEYS}
    for key in ("file", "master_file", "slave_file"):
        if f"arms.{key}" in captured:
            d[key], d[f"{key}_sha256"] = captured[f"arms.{key}"]
    reads = [f"{sha}  {name}" for k, (name, sha) in captured.items()
             if k.startswith("arms.") and ":" in k]
    if reads:  # every file the MJCF files read, each by its copy (or path) and SHA-256
        d["reads_sha256"] = list(dict.fromkeys(reads))
    used = ("file",) if d["file"] else ("master_file", "slave_file", "master_pos",
                                        "slave_pos")
    unused = {k for k in ("file", "master_file", "slave_file", "master_pos", "slave_pos")
              if k not in used}
    unused |= {f"{k}_sha256" for k in ("file", "master_file", "slave_file")
               if k in unused or not d[f"{k}_sha256"]}
    if not d["reads_sha256"]:
        unused.add("reads_sha256")
    first = ["model", *(k for k in MJCF_KEYS if k not in unused)]
    order = [*first, *(k for k in d if k not in first and k not in unused)]
    return {k: list(d[k]) if isinstance(d[k], tuple) else d[k] for k in order}

def _channel_traces(scene: Scene, captured: Mapping[str, tuple[str, str]]
                    ) -> tuple[Any, Any]:
    """``channel.trace`` and ``channel.trace_sha256``, each direction's captured copy (if
    any) in place of its file; one value when both directions agree, else a pair."""
    from mj_teleop.channel import DIRECTIONS, link_value

    ch = scene.channel
    traces, shas = [], []
    for d, name in DIRECTIONS.items():
        copy = captured.get(f"channel.trace.{name}")
        traces.append(copy[0] if copy else link_value(ch, "trace", d))
        shas.append(copy[1] if copy else link_value(ch, "trace_sha256", d))

    def one(v: list[str]) -> Any:
        return v[0] if v[0] == v[1] else tuple(v)

    return one(traces), one(shas)

def to_toml(scene: Scene, captured: Mapping[str, tuple[str, str]] | None = None) -> str:
    """The fully resolved scene as TOML; ``load_scene`` of it reproduces the run.

    ``captured``: as for ``to_dict``.
    """
    # No source path in the text: the trajectory stores it, and a run re-made
    # from the written file must give the same bytes.
    lines = ["# mj-teleop scene, fully resolved: loading this file reproduces the run", ""]
    data = to_dict(scene, captured)
    for sec, table in data.items():
        nested = {k: v for k, v in table.items() if isinstance(v, dict)}
        lines.append(f"[{sec}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in table.items() if k not in nested]
        lines.append("")
        for sub, subtable in nested.items():
            lines.append(f"[{sec}.{sub}]")
            lines += [f"{k} = {toml_value(v)}" for k, v in subtable.items()]
            lines.append("")
    return "\n".join(lines)

def toml_value(v: Any) -> str:
    """``v`` (bool, int, float, str, or a list or tuple of them) as a TOML value that reads
    back exactly; raises TypeError for anything else."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # shortest repr round-trips exactly
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")  # pragma: no cover
