"""The documentation site's checks that need no Sphinx (issue 31): both CI passes run them.

- every public name (``mj_teleop.__all__`` and each documented module's ``__all__``) is in
  the API reference (docs/reference/api.md), and each has a docstring;
- every scene key a page or the README names as inline code (`` `wall.stiffness` ``) is
  one the scene reader accepts;
- the pages' Python code blocks run (see ``python_blocks`` for the convention);
- the package's docstring examples (``>>>``) hold.

The build itself (``python -m sphinx -n -W --keep-going -b html docs docs/_build/html``,
run by .ci/run) renders the CLI and scene-key references from the code and fails on a
broken reference; these tests say which name or key is wrong without building.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import re
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
API_PAGE = DOCS / "reference" / "api.md"
sys.path.insert(0, str(DOCS / "_ext"))
from mj_teleop_reference import (  # noqa: E402
    cli_commands,
    scene_key_rows,
    scene_keys_in,
    unknown_scene_key,
)

#: The modules a user meets, each documented on API_PAGE from its ``__all__``.
DOCUMENTED = ("mj_teleop.errors", "mj_teleop.simulate", "mj_teleop.scene",
              "mj_teleop.controllers", "mj_teleop.observer", "mj_teleop.channel",
              "mj_teleop.bridge", "mj_teleop.plant", "mj_teleop.trajectory",
              "mj_teleop.metrics", "mj_teleop.analysis", "mj_teleop.sweep", "mj_teleop.compare")


# --- (a) every public name is in the API reference --------------------------------------

def autosummary_entries(text: str) -> list[str]:
    """The full dotted name of each ``.. autosummary::`` entry of a page, resolved against
    the ``.. currentmodule::`` (or ``.. automodule::``) above it."""
    entries, module, in_block = [], "", False
    for line in text.splitlines():
        m = re.match(r"\.\. (?:currentmodule|automodule):: (\S+)", line)
        if m:
            module, in_block = m[1], False
            continue
        if line.startswith(".. autosummary::"):
            in_block = True
            continue
        if in_block:
            item = line.strip()
            if not item or item.startswith(":"):
                continue
            if not line.startswith("   ") or item.startswith("```"):
                in_block = False
                continue
            item = item.lstrip("~")
            entries.append(f"{module}.{item}" if module else item)
    return entries


def _resolve(dotted: str):
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for p in parts[i:]:
            obj = getattr(obj, p)
        return obj
    raise ImportError(dotted)


def missing_from_reference(text: str, modules: tuple[str, ...]) -> list[str]:
    """Each ``module.name`` of ``modules``' ``__all__`` that the page's autosummaries lack."""
    entries = set(autosummary_entries(text))
    return [f"{m}.{n}" for m in modules for n in importlib.import_module(m).__all__
            if f"{m}.{n}" not in entries]


def test_every_documented_module_name_is_in_the_api_reference():
    text = API_PAGE.read_text(encoding="utf-8")
    for m in DOCUMENTED:
        assert f".. automodule:: {m}\n" in text, f"{API_PAGE}: no section for {m}"
    assert missing_from_reference(text, DOCUMENTED) == []


def test_every_root_name_is_in_the_api_reference():
    """``mj_teleop.X`` is documented where it is defined: some entry is the same object."""
    import mj_teleop

    entries = autosummary_entries(API_PAGE.read_text(encoding="utf-8"))
    objects = {id(_resolve(e)) for e in entries}
    missing = [n for n in mj_teleop.__all__ if id(getattr(mj_teleop, n)) not in objects]
    assert missing == []


def test_a_name_missing_from_the_reference_is_flagged():
    page = ("```{eval-rst}\n.. automodule:: mj_teleop.observer\n   :no-members:\n\n"
            ".. autosummary::\n   :toctree: generated\n\n   ForceObserver\n   ObserverParams\n"
            "```\n")
    assert missing_from_reference(page, ("mj_teleop.observer",)) == [
        "mj_teleop.observer.MomentumObserver"]


# --- (b) every public function, class and method has a docstring -------------------------

def _own_doc(obj) -> str:
    doc = obj.__doc__ if not isinstance(obj, property) else obj.fget.__doc__
    if isinstance(obj, type) and doc:
        # a dataclass or NamedTuple without a docstring gets its signature as one
        if doc.startswith(f"{obj.__name__}(") or doc == type.__doc__:
            return ""
        for base in obj.__mro__[1:]:  # an inherited docstring is not the class's own
            if base.__doc__ == doc:
                return ""
    return (doc or "").strip()


def undocumented(module: types.ModuleType, names: list[str] | None = None) -> list[str]:
    """The public functions, classes, and the classes' own public methods and properties,
    reached from ``module.__all__`` (or ``names``) that have no docstring of their own."""
    out = []
    for name in names if names is not None else module.__all__:
        obj = getattr(module, name)
        where = f"{module.__name__}.{name}"
        if inspect.isfunction(obj) or inspect.isclass(obj):
            if not _own_doc(obj):
                out.append(where)
        if inspect.isclass(obj) and obj.__module__.startswith(module.__name__.split(".")[0]):
            for attr, value in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if isinstance(value, (staticmethod, classmethod)):
                    value = value.__func__
                if (inspect.isfunction(value) or isinstance(value, property)) and not _own_doc(
                        value):
                    out.append(f"{where}.{attr}")
    return out


def test_every_public_name_has_a_docstring():
    missing = [u for m in ("mj_teleop", *DOCUMENTED)
               for u in undocumented(importlib.import_module(m))]
    assert missing == []


def test_a_function_whose_docstring_was_removed_is_flagged(monkeypatch):
    from mj_teleop import scene

    assert "mj_teleop.scene.load_scene" not in undocumented(scene)
    monkeypatch.setattr(scene.load_scene, "__doc__", None)
    assert "mj_teleop.scene.load_scene" in undocumented(scene)


def test_the_checker_sees_classes_and_methods():
    mod = types.ModuleType("mj_teleop_synthetic")

    def documented():
        """Here."""

    def bare():
        pass

    class Bare:
        def method(self):
            pass

        @property
        def prop(self):
            return 1

        def _private(self):
            pass

    class Doc:
        """Here."""

        def method(self):
            """Here."""

    Bare.__module__ = Doc.__module__ = "mj_teleop_synthetic"
    mod.__dict__.update(documented=documented, bare=bare, Bare=Bare, Doc=Doc,
                        __all__=["documented", "bare", "Bare", "Doc"])
    assert undocumented(mod) == ["mj_teleop_synthetic.bare", "mj_teleop_synthetic.Bare",
                                 "mj_teleop_synthetic.Bare.method",
                                 "mj_teleop_synthetic.Bare.prop"]


# --- (c) the scene keys the pages name are keys the reader accepts ------------------------

def pages() -> list[Path]:
    """The site's Markdown pages (not the build's output) and the README."""
    skip = ("_build", "gallery", "generated")
    found = [p for p in sorted(DOCS.rglob("*.md"))
             if not any(part in skip for part in p.relative_to(DOCS).parts)]
    return [*found, ROOT / "README.md"]


def unknown_keys(text: str) -> list[tuple[str, str]]:
    """(key, the reader's message) for each scene key in ``text`` that the reader refuses."""
    return [(k, msg) for k in scene_keys_in(text) if (msg := unknown_scene_key(k))]


def gallery_sources() -> list[Path]:
    """The gallery's sources (examples/: its header and scripts, whose text is its pages)."""
    examples = ROOT / "examples"
    return sorted([*examples.glob("*.py"), *examples.glob("*.rst"), *examples.glob("*.txt")])


@pytest.mark.parametrize("page", [*pages(), *gallery_sources()],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_the_scene_keys_a_page_names_are_accepted(page):
    assert unknown_keys(page.read_text(encoding="utf-8")) == []


def test_a_misspelt_key_in_a_page_is_flagged():
    page = "Stiffen the wall with `wall.stiffnes=1000`; `sim.dt` is the step.\n"
    (bad,) = unknown_keys(page)
    assert bad[0] == "wall.stiffnes"
    assert "unknown key 'wall.stiffnes'" in bad[1] and "did you mean 'wall.stiffness'" in bad[1]


def test_keys_of_a_kind_and_of_the_nominal_table_are_accepted():
    assert unknown_keys("`controller.b` (wave), `controller.nominal.m_m`, "
                        "`human.profile = \"sine\"`, `channel.trace.m2s`") == []
    assert [k for k, _ in unknown_keys("`controller.nominal.mass`, `arms.modle`")] == [
        "controller.nominal.mass", "arms.modle"]


def test_every_key_of_the_scene_key_reference_is_accepted():
    """The reference (generated from the schema) and the reader agree, key by key."""
    rows = [r.key for group in scene_key_rows().values() for r in group]
    assert len(rows) > 80
    assert [(k, m) for k in rows if (m := unknown_scene_key(k))] == []


def test_a_key_added_in_code_appears_in_the_scene_key_reference(monkeypatch):
    """The reference is the schema's: a section's new field is a new row, with its default."""
    import dataclasses

    from mj_teleop.scene import SECTIONS, WallConfig

    @dataclasses.dataclass(frozen=True)
    class Wider(WallConfig):
        friction: float = 0.25

    assert "wall.friction" not in {r.key for r in scene_key_rows()["wall"]}
    monkeypatch.setitem(SECTIONS, "wall", Wider)
    (row,) = [r for r in scene_key_rows()["wall"] if r.key == "wall.friction"]
    assert (row.type, row.default) == ("float", "0.25")


# --- the CLI reference is the parser's ----------------------------------------------------

def test_the_cli_reference_has_every_subcommand_and_flag():
    import argparse

    from mj_teleop.cli import build_parser

    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    commands = {c.name: c for c in cli_commands()}
    assert set(commands) == {"mj-teleop", *(f"mj-teleop {n}" for n in sub.choices)}
    for name, parser in sub.choices.items():
        shown = " ".join(a.names for a in commands[f"mj-teleop {name}"].arguments)
        for action in parser._actions:
            for flag in action.option_strings:
                assert flag in shown, f"mj-teleop {name} {flag}"


def test_a_flag_added_in_code_appears_in_the_cli_reference(monkeypatch):
    import mj_teleop.cli as cli

    build = cli.build_parser

    def with_flag():
        parser = build()
        sub = next(a for a in parser._actions if hasattr(a, "choices") and a.choices
                   and "run" in a.choices)
        sub.choices["run"].add_argument("--brand-new", type=float, default=2.5,
                                        help="a flag only this test adds")
        return parser

    monkeypatch.setattr(cli, "build_parser", with_flag)
    run = next(c for c in cli_commands() if c.name == "mj-teleop run")
    (arg,) = [a for a in run.arguments if a.names.startswith("--brand-new")]
    assert (arg.help, arg.default) == ("a flag only this test adds", "2.5")


# --- (d) the pages' Python code blocks run --------------------------------------------------

#: The convention: a fenced block whose info string is ``python`` (or ``py``) runs, the
#: blocks of one page in order in one namespace, in a temporary working folder.  A block
#: right after a line ``<!-- no-run -->`` is shown only (a sketch, or what needs a device);
#: so is every ```{code-block} python``` block.
NO_RUN = "<!-- no-run -->"
FENCE = re.compile(r"^(?P<fence>```+|~~~+)\s*(?P<info>[^\n`]*)\n(?P<body>.*?)^(?P=fence)\s*$",
                   re.M | re.S)


def python_blocks(text: str) -> list[tuple[int, str]]:
    """(line, code) of each block of ``text`` that runs, in order."""
    out = []
    for m in FENCE.finditer(text):
        if m["info"].strip().split(" ")[0] not in ("python", "py"):
            continue
        before = text[:m.start()].rstrip().rsplit("\n", 1)[-1].strip()
        if before == NO_RUN:
            continue
        out.append((text[:m.start()].count("\n") + 2, m["body"]))
    return out


def run_page(path: Path, text: str) -> None:
    """Run the page's blocks in order in one namespace; an error names the page and line."""
    namespace: dict = {"__name__": "__docs__"}
    for line, code in python_blocks(text):
        try:
            exec(compile(code, f"{path}:{line}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"{path}, the code block at line {line}: "
                                 f"{type(exc).__name__}: {exc}") from exc


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    yield tmp_path
    import matplotlib.pyplot as plt

    plt.close("all")


@pytest.mark.slow
@pytest.mark.parametrize("page", [p for p in pages()
                                  if python_blocks(p.read_text(encoding="utf-8"))],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_the_code_blocks_of_a_page_run(page, in_tmp):
    run_page(page, page.read_text(encoding="utf-8"))


def test_which_blocks_run_and_a_broken_one_fails(in_tmp):
    page = ("# A page\n\n```python\nx = 2\n```\n\n<!-- no-run -->\n```python\nraise SystemExit\n"
            "```\n\n```{code-block} python\nraise SystemExit\n```\n\n```py\nassert x == 2\n```\n"
            "\n```bash\nexit 1\n```\n")
    assert [line for line, _ in python_blocks(page)] == [4, 17]
    run_page(Path("page.md"), page)  # the shown-only blocks do not run; x is shared
    broken = page.replace("assert x == 2", "assert x == 3")
    with pytest.raises(AssertionError, match=r"page\.md, the code block at line 17"):
        run_page(Path("page.md"), broken)


# --- (e) the docstring examples -----------------------------------------------------------

def doctest_modules() -> list[str]:
    """The package's modules whose source has a ``>>>`` example."""
    src = ROOT / "src"
    return sorted(".".join(p.relative_to(src).with_suffix("").parts).removesuffix(".__init__")
                  for p in (src / "mj_teleop").rglob("*.py") if ">>> " in p.read_text("utf-8"))


def test_there_are_docstring_examples():
    assert len(doctest_modules()) >= 5


@pytest.mark.parametrize("name", doctest_modules())
def test_the_docstring_examples_hold(name, in_tmp):
    module = importlib.import_module(name)
    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner(
        optionflags=doctest.ELLIPSIS)
    tests = [t for t in finder.find(module) if t.examples]
    assert tests, f"{name}: no example found (the source has '>>> ')"
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"


def test_a_wrong_docstring_example_fails():
    def f():
        """>>> 1 + 1
        3
        """

    runner = doctest.DocTestRunner()
    for t in doctest.DocTestFinder().find(f, "f", globs={}):
        runner.run(t, out=lambda s: None)
    assert runner.summarize(verbose=False).failed == 1
