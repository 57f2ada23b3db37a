"""The package's surface: ``__all__`` in every public module, a docstring on every
public function, class and method, a root that resolves every name it lists, and
the pages' Python examples run in test_docs (README included)."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import sys
from pathlib import Path

import pytest

import mj_teleop as mt

ROOT = Path(__file__).resolve().parents[1]


def _public_modules() -> list[str]:
    names = ["mj_teleop"]
    for info in pkgutil.walk_packages(mt.__path__, "mj_teleop."):
        if not any(part.startswith("_") for part in info.name.split(".")[1:]):
            names.append(info.name)
    return sorted(names)


PUBLIC = _public_modules()


def _own_public(module_name: str) -> list[tuple[str, object]]:
    """The functions and classes a module lists in ``__all__`` and defines itself."""
    module = importlib.import_module(module_name)
    out = []
    for name in module.__all__:
        obj = getattr(module, name)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module_name:
            out.append((name, obj))
    return out


@pytest.mark.parametrize("module_name", PUBLIC)
def test_every_public_module_declares_its_names(module_name):
    module = importlib.import_module(module_name)
    assert isinstance(getattr(module, "__all__", None), list), f"{module_name} has no __all__"
    missing = [n for n in module.__all__ if not hasattr(module, n)]
    assert not missing, f"{module_name}.__all__ names what it lacks: {missing}"
    assert len(set(module.__all__)) == len(module.__all__), f"{module_name}: a name twice"


def _undocumented(module_name: str) -> list[str]:
    bad = []
    for name, obj in _own_public(module_name):
        if not (obj.__doc__ or "").strip() or (
                inspect.isclass(obj) and obj.__doc__ == inspect.getdoc(obj.__mro__[1])
                and obj.__mro__[1] is not object):
            bad.append(f"{module_name}.{name}")
        if not inspect.isclass(obj):
            continue
        for attr, member in vars(obj).items():
            if attr.startswith("_"):
                continue
            func = member.fget if isinstance(member, property) else getattr(
                member, "__func__", member)
            # A method that implements a documented base's (inspect.getdoc inherits)
            # is documented there.
            if inspect.isfunction(func) and not inspect.getdoc(getattr(obj, attr)):
                bad.append(f"{module_name}.{name}.{attr}")
    return bad


@pytest.mark.parametrize("module_name", PUBLIC)
def test_every_public_function_class_and_method_has_a_docstring(module_name):
    bad = _undocumented(module_name)
    assert not bad, "no docstring: " + ", ".join(bad)


def test_the_docstring_check_finds_an_undocumented_function(monkeypatch):
    import mj_teleop.ticks as ticks

    def undocumented():
        pass

    undocumented.__module__ = "mj_teleop.ticks"
    monkeypatch.setattr(ticks, "undocumented", undocumented, raising=False)
    monkeypatch.setattr(ticks, "__all__", [*ticks.__all__, "undocumented"])
    assert _undocumented("mj_teleop.ticks") == ["mj_teleop.ticks.undocumented"]


def test_the_root_resolves_every_name_it_lists():
    importlib.import_module("mj_teleop.compare")  # the subpackages imported first
    importlib.import_module("mj_teleop.sweep.grid")
    from mj_teleop import compare, controllers, simulate, sweep  # compare, sweep: functions

    for name in mt.__all__:
        assert getattr(mt, name) is not None, name
    assert set(mt.__all__) <= set(dir(mt))
    # A subpackage of the same name does not replace the function on the root.
    assert inspect.isfunction(mt.sweep) and mt.sweep is sys.modules["mj_teleop.sweep"].sweep
    assert mt.compare is sys.modules["mj_teleop.compare"].compare
    assert mt.run is simulate.run and mt.register is controllers.register
    assert sweep is mt.sweep and compare is mt.compare  # ``from mj_teleop import`` too
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        mt.nope  # noqa: B018


#: A function body (its docstring aside) longer than this says why, in a ``# Long:``
#: comment inside it.
LONG = 60


def long_functions_without_a_reason(source: str) -> list[tuple[str, int, int]]:
    """``(name, line, body lines)`` of each function over ``LONG`` lines with no reason."""
    lines = source.splitlines()
    out = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        body = node.body
        if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and len(body) > 1:
            body = body[1:]
        length = body[-1].end_lineno - body[0].lineno + 1
        text = lines[node.lineno - 1:node.end_lineno]
        if length > LONG and not any(line.strip().startswith("# Long: ") for line in text):
            out.append((node.name, node.lineno, length))
    return out


def test_a_function_over_sixty_lines_says_why():
    bad = [f"{p.relative_to(ROOT)}:{line} {name} ({n} lines)"
           for p in sorted((ROOT / "src" / "mj_teleop").rglob("*.py"))
           for name, line, n in long_functions_without_a_reason(p.read_text(encoding="utf-8"))]
    assert not bad, "over 60 lines, no '# Long:' reason: " + ", ".join(bad)
    body = "\n".join(f"    x{i} = {i}" for i in range(LONG + 1))
    assert long_functions_without_a_reason(f"def f():\n    'doc'\n{body}\n") == [("f", 1, 61)]
    assert not long_functions_without_a_reason(f"def f():\n    # Long: why.\n{body}\n")


def test_what_the_api_tutorial_calls_stable_exists():
    # Each `Name` (`method`, ...) of the first-run tutorial's "What is stable"
    # paragraph: the name in mj_teleop (or mj_teleop.analysis, mj_teleop.identify) and
    # each method on it.
    import mj_teleop.analysis as analysis
    import mj_teleop.identify as identify

    # the paragraph lives in the first-run tutorial's Python API section (docs/)
    text = (ROOT / "docs" / "tutorials" / "first-run.md").read_text(encoding="utf-8")
    start = text.index("**What is stable.**")
    para = text[start:text.index("\n\n", start)].replace("\n", " ")
    homes = (mt, analysis, identify)
    found = 0
    listed = r"`(?:\w+\.)*(\w+)` \((?:with )?((?:`\w+`,? ?(?:and )?)+)\)"
    for name, methods in re.findall(listed, para):
        owner = next((getattr(h, name) for h in homes if hasattr(h, name)), None)
        assert owner is not None, name
        for method in re.findall(r"`(\w+)`", methods):
            assert hasattr(owner, method), f"first-run.md: {name}.{method} does not exist"
            found += 1
    assert found == 23, found  # every method the paragraph names was checked
    for name in re.findall(r"`(\w+)`", para):
        if name[0].isupper():  # the classes and errors it names
            assert any(hasattr(h, name) for h in homes), name
