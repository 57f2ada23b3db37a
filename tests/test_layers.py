"""The layering of the package, as the table in ``layers.toml`` says it.

Two checks: every import statement in ``src/mj_teleop`` (module level and inside
functions, relative or absolute) against the table, read from the source with
``ast``; and, for every entry of the table, what importing it really loads in a
fresh interpreter (so that a lazy package root, or a chain of imports, cannot
smuggle MuJoCo into a pure module).
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "mj_teleop"
TABLE = ROOT / "layers.toml"


@dataclass(frozen=True)
class Layer:
    name: str
    modules: tuple[str, ...]
    imports: frozenset[str]
    deferred: frozenset[str]


def read_table(text: str) -> tuple[list[Layer], dict[str, frozenset[str]]]:
    """The layers bottom-up and the restricted stdlib modules, checked: a layer names
    only layers below it."""
    raw = tomllib.loads(text)
    layers: list[Layer] = []
    for entry in raw["layer"]:
        layer = Layer(entry["name"], tuple(entry["modules"]), frozenset(entry["imports"]),
                      frozenset(entry["deferred"]))
        names = {lay.name for lay in layers}
        every = {e["name"] for e in raw["layer"]}
        for dep in layer.imports | layer.deferred:
            assert dep not in every or dep in names, (
                f"layers.toml: layer {layer.name!r} names {dep!r}, which is not below it")
        layers.append(layer)
    return layers, {k: frozenset(v) for k, v in raw.get("stdlib", {}).items()}


LAYERS, STDLIB = read_table(TABLE.read_text(encoding="utf-8"))
BY_NAME = {layer.name: layer for layer in LAYERS}
EXTERNAL = frozenset(n for layer in LAYERS for n in layer.imports | layer.deferred
                     if n not in BY_NAME)


def layer_of(module: str) -> Layer | None:
    """The entry naming ``module`` or the longest one it is inside (``mj_teleop``
    alone is the root, never a prefix)."""
    best, length = None, -1
    for layer in LAYERS:
        for entry in layer.modules:
            inside = module == entry or (entry != "mj_teleop" and module.startswith(entry + "."))
            if inside and len(entry) > length:
                best, length = layer, len(entry)
    return best


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_submodule(name: str) -> bool:
    rel = Path(*name.split("."))
    return (PACKAGE.parent / rel).with_suffix(".py").exists() or (
        PACKAGE.parent / rel / "__init__.py").exists()


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports_of(source: str, module: str, is_package: bool) -> list[tuple[str, int, bool]]:
    """``(imported module, line, inside a function)`` for each import in ``source``,
    ``if TYPE_CHECKING:`` bodies skipped, relative names resolved, ``from p import m``
    naming the submodule ``p.m`` where there is one."""
    found: list[tuple[str, int, bool]] = []
    package = module if is_package else module.rpartition(".")[0]

    def visit(node: ast.AST, in_function: bool) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child, in_function)
            return
        if isinstance(node, ast.Import):
            found.extend((a.name, node.lineno, in_function) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                source_module = ".".join(base + ([node.module] if node.module else []))
            else:
                source_module = node.module or ""
            for alias in node.names:
                sub = f"{source_module}.{alias.name}"
                named = sub if source_module.startswith("mj_teleop") and is_submodule(sub) \
                    else source_module
                found.append((named, node.lineno, in_function))
        inner = in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                 ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(ast.parse(source), False)
    return found


def violations(source: str, module: str, is_package: bool = False,
               where: str = "<source>") -> list[str]:
    """Each import of ``source`` (the text of ``module``) that the table refuses, said
    with the file, the line, what it imports and what the table allows there."""
    layer = layer_of(module)
    if layer is None:
        return [f"{where}: {module} is in no layer of layers.toml"]
    bad = []
    for name, line, in_function in imports_of(source, module, is_package):
        top = name.split(".")[0]
        if top == "mj_teleop":
            target = layer_of(name)
            dep = target.name if target else None
            if dep == layer.name:
                continue
        elif top in sys.stdlib_module_names:
            if top in STDLIB and layer.name not in STDLIB[top]:
                bad.append(f"{where}:{line}: imports {name} (stdlib); layers.toml [stdlib] "
                           f"allows it in {sorted(STDLIB[top]) or 'no layer'}, not in "
                           f"{layer.name!r}")
            continue
        else:
            dep = top
        if dep in layer.imports or (in_function and dep in layer.deferred):
            continue
        level = "inside a function" if in_function else "at module level"
        allowed = sorted(layer.imports | layer.deferred) if in_function else sorted(layer.imports)
        bad.append(f"{where}:{line}: layer {layer.name!r} imports {name} ({dep or 'no layer'}) "
                   f"{level}; layers.toml allows there {allowed}")
    return bad


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_is_in_a_layer_and_every_entry_names_modules():
    modules = {module_name(p) for p in SOURCES}
    assert not [m for m in modules if layer_of(m) is None]
    for layer in LAYERS:
        for entry in layer.modules:
            assert entry in modules, f"layers.toml: {layer.name}: no module {entry}"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_follow_the_table(path):
    bad = violations(path.read_text(encoding="utf-8"), module_name(path),
                     path.name == "__init__.py", where=str(path.relative_to(ROOT)))
    assert not bad, "\n".join(bad)


def test_the_checker_refuses_what_the_table_refuses():
    src = ("from typing import TYPE_CHECKING\n"
           "import numpy\n"
           "from mj_teleop.channel import DIRECTIONS\n"
           "if TYPE_CHECKING:\n    from mj_teleop.scene import Scene\n"
           "def f():\n    import mujoco\n    from mj_teleop.files import npz_bytes\n"
           "    import matplotlib\n"
           "from . import twoport\n"
           "from .. import scene\n"
           "import argparse\n"
           "import pandas\n")
    bad = violations(src, "mj_teleop.analysis.fake")
    assert [b.split(":")[1] for b in bad] == ["7", "11", "12", "13"], bad
    assert "imports mujoco (mujoco) inside a function" in bad[0]
    assert "imports mj_teleop.scene (scene) at module level" in bad[1]
    assert "argparse (stdlib)" in bad[2] and "['cli']" in bad[2]
    # Deferred is deferred only: files at module level is refused in the analysis.
    assert violations("from mj_teleop.files import npz_bytes\n", "mj_teleop.analysis.x")
    assert violations("import os\n", "mj_teleop.nowhere") == [
        "<source>: mj_teleop.nowhere is in no layer of layers.toml"]
    # A layer may not name a layer above it.
    with pytest.raises(AssertionError, match="'low' names 'high', which is not below it"):
        read_table('[[layer]]\nname = "low"\nmodules = []\nimports = ["high"]\ndeferred = []\n'
                   '[[layer]]\nname = "high"\nmodules = []\nimports = []\ndeferred = []\n')


def _closure(layer: Layer) -> tuple[set[str], set[str]]:
    """The layers and third-party packages importing ``layer`` may load (module level,
    transitively)."""
    layers, external, todo = {layer.name}, set(), [layer]
    while todo:
        for dep in todo.pop().imports:
            if dep in BY_NAME:
                if dep not in layers:
                    layers.add(dep)
                    todo.append(BY_NAME[dep])
            else:
                external.add(dep)
    return layers, external


ENTRIES = [(layer.name, entry) for layer in LAYERS for entry in layer.modules]


@pytest.mark.slow
@pytest.mark.parametrize(("layer", "entry"), ENTRIES, ids=[e for _, e in ENTRIES])
def test_importing_an_entry_loads_only_its_layers(layer, entry):
    code = ("import json, sys; import " + entry + "; "
            "print(json.dumps(sorted(m for m in sys.modules "
            "if m == 'mj_teleop' or m.startswith('mj_teleop.') or '.' not in m)))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout)
    layers, external = _closure(BY_NAME[layer])
    # Python loads the packages around a module first (the root, ``mj_teleop.plant``
    # for ``mj_teleop.plant.params``): a package is let through when a module inside it
    # is; what it loads in turn is checked like the rest.
    own = {m: layer_of(m) for m in loaded if m.split(".")[0] == "mj_teleop"}
    allowed = {m for m, lay in own.items() if lay is not None and lay.name in layers}
    allowed |= {".".join(entry.split(".")[:k]) for k in range(1, entry.count(".") + 1)}
    allowed |= {m for m in own if any(a.startswith(m + ".") for a in allowed)}
    stray = sorted(m for m in own if m not in allowed)
    heavy = sorted(m for m in loaded if m in EXTERNAL and m not in external)
    assert not stray and not heavy, (
        f"import {entry} ({layer}) loads {stray + heavy}; layers.toml lets it load "
        f"{sorted(layers)} and {sorted(external)}")


def _architecture_section() -> str:
    text = (ROOT / "docs" / "explanation" / "code-architecture.md").read_text(encoding="utf-8")
    return text[:text.index("One control tick")]


def test_the_architecture_page_names_every_module_and_only_real_ones():
    lines = _architecture_section().splitlines()
    missing = []
    for path in SOURCES:
        rel = path.relative_to(PACKAGE).as_posix()
        if rel == "__init__.py":
            rel_ok = any("`__init__.py`" in line and "**api**" in line for line in lines)
        elif "/" in rel:
            pkg, name = rel.rsplit("/", 1)
            rel_ok = any(f"`{rel}`" in line or (f"`{pkg}/`" in line and f"`{name}`" in line)
                         for line in lines)
        else:
            rel_ok = any(f"`{rel}`" in line for line in lines)
        if not rel_ok:
            missing.append(rel)
    assert not missing, f"docs/explanation/code-architecture.md does not name {missing}"
    named = {m for line in lines for m in re.findall(r"`([\w/]+\.py)`", line)
             if "/" in m}
    assert not [m for m in named if not (PACKAGE / m).exists() and not (ROOT / m).exists()]
    # Each layer of the table is a paragraph of the section, in the table's order.
    positions = [_architecture_section().index(f"**{layer.name}**") for layer in LAYERS]
    assert positions == sorted(positions)
