"""What the reference pages are generated from, read from the code (no Sphinx needed).

``mj_teleop_docs`` (the Sphinx extension) renders these; ``tests/test_docs.py`` checks the
pages with them.  One home each:

- the CLI: ``mj_teleop.cli.build_parser()``, the parser ``mj-teleop`` itself runs;
- the scene keys: the schema's dataclasses (``mj_teleop.scene.SECTIONS``, the fields
  ``from_dict`` accepts), ``BOUNDS`` (what ``validate`` accepts of each number), and each
  controller kind's own config dataclass (``controllers.specs()``);
- whether a key written in a page exists: ``mj_teleop.scene.from_dict``, the reader
  itself, is asked (``unknown_scene_key``).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
from dataclasses import dataclass

__all__ = ["CliArgument", "CliCommand", "KeyRow", "SCENE_KEY", "cli_commands", "scene_key_rows",
           "scene_keys_in", "unknown_scene_key"]


@dataclass(frozen=True)
class CliArgument:
    """One argument of a subcommand: its flags (or metavar), help, default, choices."""

    names: str
    help: str
    default: str
    choices: str
    required: bool


@dataclass(frozen=True)
class CliCommand:
    """One subcommand: ``mj-teleop <name>``, its usage line, description and arguments."""

    name: str
    help: str
    usage: str
    description: str
    arguments: tuple[CliArgument, ...]
    epilog: str


def _arguments(parser: argparse.ArgumentParser) -> tuple[CliArgument, ...]:
    formatter = parser._get_formatter()
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) or action.help == argparse.SUPPRESS:
            continue
        if action.option_strings:
            metavar = ""
            if action.nargs != 0:
                metavar = " " + formatter._format_args(action, action.dest.upper())
            names = ", ".join(action.option_strings) + metavar
        else:
            names = formatter._format_args(action, action.dest)
        help_text = formatter._expand_help(action) if action.help else ""
        default = action.default
        shown = ("" if default in (None, argparse.SUPPRESS) or action.nargs == 0
                 or isinstance(action, argparse._HelpAction) else repr(default))
        choices = ", ".join(map(str, action.choices)) if action.choices else ""
        out.append(CliArgument(names, help_text, shown, choices, bool(action.required)))
    return tuple(out)


def cli_commands() -> list[CliCommand]:
    """Every ``mj-teleop`` subcommand (and the top-level command first), from the parser."""
    from mj_teleop.cli import build_parser

    parser = build_parser()
    commands = [CliCommand(parser.prog, "", parser.format_usage().strip(),
                           parser.description or "", _arguments(parser), parser.epilog or "")]
    helps = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                commands.append(CliCommand(
                    f"{parser.prog} {name}", helps.get(name, ""), sub.format_usage().strip(),
                    sub.description or "", _arguments(sub), sub.epilog or ""))
    return commands


@dataclass(frozen=True)
class KeyRow:
    """One scene key: ``section.key``, its type, default, and what is accepted."""

    key: str
    type: str
    default: str
    accepted: str
    note: str = ""


def _type_name(f: dataclasses.Field) -> str:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    return t.replace("NominalConfig | None", "table")


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "(the plant's)"
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if isinstance(value, str) else str(value)


def _choices() -> dict[str, tuple[str, ...]]:
    """The keys the validator checks against a list of names, and that list."""
    from mj_teleop import controllers
    from mj_teleop.channel import DISTRIBUTIONS, MODELS
    from mj_teleop.scene import ARM_KINDS, HUMAN_KINDS, PROFILES

    return {"controller.kind": tuple(controllers.specs()), "human.kind": HUMAN_KINDS,
            "human.profile": PROFILES, "arms.model": ARM_KINDS, "channel.model": MODELS,
            "channel.distribution": DISTRIBUTIONS}


def _accepted(key: str, choices: dict[str, tuple[str, ...]]) -> str:
    from mj_teleop.scene import BOUNDS

    if key in BOUNDS:
        lo, hi, unit = BOUNDS[key]
        return f"{lo:g} to {hi:g} {unit}"
    if key in choices:
        return ", ".join(choices[key])
    return ""


def scene_key_rows() -> dict[str, list[KeyRow]]:
    """Each section's keys (``controller.nominal`` and each kind's own keys their own
    groups), in the schema's order: {group: rows}."""
    from mj_teleop import controllers
    from mj_teleop.scene import SECTIONS
    from mj_teleop.scene.schema import NominalConfig

    choices = _choices()
    groups: dict[str, list[KeyRow]] = {}
    for sec, cls in SECTIONS.items():
        rows = []
        for f in dataclasses.fields(cls):
            if f.name == "options":  # the kind's own keys: their groups below
                continue
            key = f"{sec}.{f.name}"
            pair = sec == "channel" and f.name not in ("T1", "T2")
            rows.append(KeyRow(key, _type_name(f), _default(f), _accepted(key, choices),
                               "one value, or [master→slave, slave→master]" if pair else ""))
        groups[sec] = rows
    groups["controller.nominal"] = [
        KeyRow(f"controller.nominal.{f.name}", _type_name(f), "(the plant's)",
               _accepted(f"controller.nominal.{f.name}", choices))
        for f in dataclasses.fields(NominalConfig)]
    for kind, spec in controllers.specs().items():
        if spec.config is None:
            continue
        groups[f"controller (kind = {kind!r})"] = [
            KeyRow(f"controller.{f.name}", _type_name(f), _default(f),
                   ", ".join(k for k in choices["controller.kind"] if k != kind)
                   if f.name == "base" else "")
            for f in dataclasses.fields(spec.config) if f.name != "base_options"]
    return groups


#: A scene key as pages write it: ``section.key`` or ``controller.nominal.key``, optionally
#: followed by ``= value`` (``wall.stiffness=1000``).  Three dotted parts other than
#: ``controller.nominal.*`` are something else (``channel.trace.m2s``, a module path).
SCENE_KEY = re.compile(
    r"(?P<key>(?P<sec>sim|plant|channel|controller|human|wall|arms)\.(?P<name>[A-Za-z_]\w*)"
    r"(?:\.(?P<sub>[A-Za-z_]\w*))?)(?:\s*=.*)?", re.S)


#: ``name.suffix`` that is a file, not a key.
FILE_SUFFIXES = frozenset({"py", "toml", "md", "rst", "csv", "xml", "json", "npz", "txt", "png",
                           "svg", "mp4", "html", "yaml", "yml", "parquet", "nc", "rrd", "bib"})


def scene_keys_in(text: str) -> list[str]:
    """The scene keys named in ``text``'s inline code (`` `section.key` ``, in Markdown or
    rST): each whole code span that is one key, or one key ``= value``."""
    keys = []
    for span in re.findall(r"(?<!`)``?([^`\n]+?)``?(?!`)", text):
        m = SCENE_KEY.fullmatch(span.strip())
        if not m:
            continue
        if m["name"] in FILE_SUFFIXES and not m["sub"]:
            continue  # channel.py, scene.toml: a file
        if m["sub"] and not (m["sec"] == "controller" and m["name"] == "nominal"):
            continue  # channel.trace.m2s, plant.arms.mjcf_arms: not a key
        keys.append(m["key"])
    return keys


def unknown_scene_key(key: str) -> str | None:
    """None if the scene reader accepts ``key`` (for the default controller kind or some
    kind), or it is another name (a section's derived value, ``sim.substeps``; a name in the
    module of that name, ``channel.loss_bursts``), else the reader's message.  The reader is
    asked: ``from_dict`` with the key set to a value of no type a key takes, so an accepted
    key fails on its value, an unknown one on its name."""
    import importlib.util

    from mj_teleop import controllers
    from mj_teleop.errors import SceneError
    from mj_teleop.scene import SECTIONS, from_dict

    parts = key.split(".")
    if len(parts) == 2 and isinstance(getattr(SECTIONS[parts[0]], parts[1], None), property):
        return None  # a value derived from the keys (sim.substeps, sim.tick): not a key, a name
    try:  # mj_teleop.channel.loss_bursts, mj_teleop.plant.arms: a module's name
        module = importlib.import_module(f"mj_teleop.{parts[0]}")
        if hasattr(module, parts[1]) or importlib.util.find_spec(
                f"mj_teleop.{parts[0]}.{parts[1]}") is not None:
            return None
    except ImportError:
        pass
    probe = object()
    message = None
    for kind in (None, *controllers.specs()):
        table: dict = {}
        data = {parts[0]: table}
        for p in parts[1:-1]:
            table = table.setdefault(p, {})
        table[parts[-1]] = probe
        if kind is not None and parts[0] == "controller" and parts[1] != "kind":
            data["controller"]["kind"] = kind
        try:
            from_dict(data)
        except SceneError as exc:
            if "unknown key" not in str(exc):
                return None
            message = message or str(exc)
        except Exception:  # noqa: BLE001 (any other refusal is of the value, not the key)
            return None
        else:
            return None
        if parts[0] != "controller":
            break
    return message
