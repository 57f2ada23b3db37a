"""The project's own Sphinx extension: reference pages generated from the code.

- ``{mj-teleop-cli}``: the CLI reference, from ``mj_teleop.cli.build_parser()`` (every
  subcommand: usage, description, each argument with its help, default and choices).
- ``{mj-teleop-scene-keys}``: the scene keys, from the schema and the validator's
  ``BOUNDS`` (``mj_teleop_reference.scene_key_rows``).
- A scene key written as inline code in a page (`` `wall.stiffness` ``) that the scene
  reader refuses is a build warning (an error under ``-W``).
- A cross-reference to an object by the module that defines it
  (``mj_teleop.scene.schema.Scene``, as autodoc writes type hints) resolves to where
  that same object is documented (``mj_teleop.scene.Scene``); one not documented under
  any name stays unresolved (a nitpicky warning).
"""

from __future__ import annotations

import importlib
import inspect
import re
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from mj_teleop_reference import cli_commands, scene_key_rows, scene_keys_in, unknown_scene_key
from sphinx.application import Sphinx
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

logger = logging.getLogger(__name__)


def _para(text: str) -> nodes.paragraph:
    return nodes.paragraph(text, text)


def _table(headers: list[str], rows: list[list[nodes.Node | str]],
           widths: list[int]) -> nodes.table:
    table = nodes.table(classes=["mj-teleop-reference"])
    group = nodes.tgroup(cols=len(headers))
    table += group
    for w in widths:
        group += nodes.colspec(colwidth=w)
    head = nodes.thead()
    group += head
    row = nodes.row()
    for h in headers:
        row += nodes.entry("", _para(h))
    head += row
    body = nodes.tbody()
    group += body
    for cells in rows:
        row = nodes.row()
        for cell in cells:
            entry = nodes.entry()
            if isinstance(cell, nodes.Node):
                entry += cell
            elif cell:
                entry += _para(cell)
            row += entry
        body += row
    return table


def _literal(text: str) -> nodes.paragraph:
    p = nodes.paragraph()
    p += nodes.literal(text, text)
    return p


class _SectionDirective(SphinxDirective):
    def section(self, title: str, anchor: str) -> nodes.section:
        section = nodes.section(ids=[anchor], names=[anchor])
        section += nodes.title(title, title)
        self.state.document.note_explicit_target(section)
        return section


class CliDirective(_SectionDirective):
    """``mj-teleop`` and each subcommand, from the parser the command runs."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        out: list[nodes.Node] = []
        for cmd in cli_commands():
            anchor = "cli-" + (cmd.name.split(" ", 1)[1] if " " in cmd.name else "mj-teleop")
            section = self.section(cmd.name, anchor)
            section += nodes.literal_block(cmd.usage, cmd.usage, language="text")
            for text in (cmd.description or cmd.help, cmd.epilog):
                if text:
                    section += nodes.literal_block(text, text, language="text",
                                                   classes=["mj-teleop-cli-text"]) \
                        if "\n" in text.strip() else _para(text)
            rows = []
            for a in cmd.arguments:
                what = a.help
                if a.choices:
                    what += f" (one of: {a.choices})"
                if a.required:
                    what += " (required)"
                rows.append([_literal(a.names), what, _literal(a.default) if a.default else ""])
            section += _table(["argument", "meaning", "default"], rows, [25, 60, 15])
            out.append(section)
        return out


class SceneKeysDirective(_SectionDirective):
    """Each scene section's keys, with type, default and accepted values."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        from mj_teleop import controllers
        from mj_teleop.scene import SECTIONS
        from mj_teleop.scene.schema import NominalConfig

        docs = {sec: cls.__doc__ for sec, cls in SECTIONS.items()}
        docs["controller.nominal"] = NominalConfig.__doc__
        for kind, spec in controllers.specs().items():
            if spec.config is not None:
                docs[f"controller (kind = {kind!r})"] = spec.config.__doc__
        out: list[nodes.Node] = []
        for group, rows in scene_key_rows().items():
            if group.startswith("controller ("):
                title = f"[controller], kind = {group.split('=', 1)[1].strip(' )')}"
            else:
                title = f"[{group}]"
            anchor = "keys-" + group.replace(" (kind = ", "-").replace("'", "").replace(
                ")", "").replace(".", "-")
            section = self.section(title, anchor)
            doc = docs.get(group)
            if doc:
                section += self.parse_docstring(doc)
            cells = [[_literal(r.key), r.type, _literal(r.default),
                      "; ".join(x for x in (r.accepted, r.note) if x)] for r in rows]
            section += _table(["key", "type", "default", "accepted"], cells, [25, 20, 20, 35])
            out.append(section)
        return out

    def parse_docstring(self, doc: str) -> list[nodes.Node]:
        import inspect

        container = nodes.container(classes=["mj-teleop-scene-doc"])
        lines = StringList(inspect.cleandoc(doc).splitlines(), source="mj_teleop.scene.schema")
        self.state.nested_parse(lines, 0, container)
        return container.children


def check_scene_keys(app: Sphinx, doctree: nodes.document) -> None:
    """Warn at each inline-code scene key of a page that the scene reader refuses."""
    docname = app.env.docname
    if docname.startswith("reference/generated/"):
        return  # the docstrings (which also name functions: ``channel.loss_bursts``)
    for node in doctree.findall(nodes.literal):
        for key in scene_keys_in(f"`{node.astext()}`"):
            problem = unknown_scene_key(key)
            if problem:
                logger.warning("scene key `%s` is not one the scene reader accepts: %s",
                               key, problem, location=node, type="mj_teleop",
                               subtype="scene_key")


def _lookup(target: str) -> Any:
    parts = target.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for p in parts[i:]:
                obj = getattr(obj, p)
        except AttributeError:
            return None
        return obj
    return None


_documented: dict[int, str] = {}


def resolve_canonical(app: Sphinx, env: Any, node: nodes.Element,
                      contnode: nodes.Element) -> nodes.Node | None:
    """A ``py`` reference to ``mj_teleop.<defining module>.<name>`` that is not documented
    by that name (or not as that kind of object): resolved to the documented name of the
    same object, if there is one; else it stays unresolved (a nitpicky warning)."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    if not target.startswith("mj_teleop."):
        return None
    obj = _lookup(target)
    if obj is None or isinstance(obj, (int, float, str, bool, tuple, type(None))):
        return None
    domain = env.get_domain("py")
    if not _documented:
        for name, entry in domain.objects.items():
            if entry.objtype in ("class", "function", "exception", "method", "property",
                                 "attribute", "data", "module"):
                found = _lookup(name)
                if found is not None and not isinstance(found, (int, float, str, bool,
                                                                type(None))):
                    _documented.setdefault(id(found), name)
    name = _documented.get(id(obj))
    if name is None:
        return None
    # By its documented name; as any kind of object: an annotation's class reference to a
    # type alias finds it documented as data (``RowsFunction``)
    node = node.deepcopy()
    node["reftarget"] = name
    return domain.resolve_xref(env, node["refdoc"], app.builder, "obj", name, node, contnode)


_first_lines: dict[str, str] = {}
_CODE = re.compile(r"(``.+?``|:\w+:`[^`]+`|`[^`]+`)")


def plain_bars(lines: list[str]) -> None:
    """The project's docstrings write math as plain text: ``|x|`` is an absolute value, not
    an rST substitution; each ``|`` outside code, literal blocks and examples is escaped
    (in place), so ``help()`` and the site read alike."""
    literal = None  # the indent of the paragraph that opened a literal block (``::``)
    example = False
    for i, line in enumerate(lines):
        stripped = line.strip()
        indent = len(line) - len(line.lstrip())
        if literal is not None:
            if not stripped or indent > literal:
                continue
            literal = None
        if stripped.startswith(">>>"):
            example = True
        if example:
            example = bool(stripped)
            continue
        if "|" in line:
            parts = _CODE.split(line)
            lines[i] = "".join(p if k % 2 else re.sub(r"(?<!\\)\|", r"\\|", p)
                               for k, p in enumerate(parts))
        if stripped.endswith("::"):
            literal = indent


def _before_napoleon(app: Sphinx, what: str, name: str, obj: Any, options: Any,
                     lines: list[str]) -> None:
    """Two fixes to what autodoc hands napoleon.

    A module constant without a ``#:`` comment has no docstring of its own, and autodoc
    gives it its type's (``dict``'s): that is dropped.  Napoleon reads the first line
    ``x: y`` of an attribute's or property's docstring as "type x, description y"; the
    project's first lines are prose ("The control tick (s): ...", the type is the
    annotation's): the line is remembered, to be restored after napoleon
    (``_after_napoleon``)."""
    if name.startswith("mj_teleop"):
        plain_bars(lines)
    type_doc = type(obj).__doc__
    if what in ("data", "attribute") and lines and isinstance(type_doc, str) and (
            "\n".join(lines).strip() == inspect.cleandoc(type_doc).strip()):
        lines.clear()
    if what in ("attribute", "property", "data") and lines:
        _first_lines[name] = lines[0]


def _after_napoleon(app: Sphinx, what: str, name: str, obj: Any, options: Any,
                    lines: list[str]) -> None:
    first = _first_lines.pop(name, None)
    if first is None:
        return
    for i, line in enumerate(lines):
        if line.startswith(":type: "):
            kind = line.removeprefix(":type: ")
            if first.startswith(kind):
                del lines[i]
                if i and not lines[i - 1].strip():
                    del lines[i - 1]
                lines[0] = first
            return


def factory_defaults(app: Sphinx, what: str, name: str, obj: Any, options: Any,
                     signature: str | None, return_annotation: str | None) -> Any:
    """A dataclass field with a ``default_factory`` has the default ``<factory>`` in its
    class's signature: not Python, so Sphinx would split the signature at its commas
    (``dict[Reason, int]`` cut in two); it is shown as ``...``, "made on each call"."""
    if signature and "<factory>" in signature:
        return signature.replace("=<factory>", "=...").replace("= <factory>", "= ..."), \
            return_annotation
    return None


def reset_matplotlib(gallery_conf: dict, fname: str) -> None:
    """sphinx-gallery's ``reset_modules``: each example starts from matplotlib's defaults,
    so an ``rcParams`` change in one stays in it."""
    import matplotlib

    matplotlib.rcdefaults()
    matplotlib.use("Agg")


def _reset(app: Sphinx, env: Any, docnames: Any) -> None:
    _documented.clear()


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("mj-teleop-cli", CliDirective)
    app.add_directive("mj-teleop-scene-keys", SceneKeysDirective)
    app.connect("doctree-read", check_scene_keys)
    app.connect("missing-reference", resolve_canonical)
    app.connect("env-before-read-docs", _reset)
    app.connect("autodoc-process-docstring", _before_napoleon, priority=400)
    app.connect("autodoc-process-signature", factory_defaults)
    app.connect("autodoc-process-docstring", _after_napoleon, priority=600)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
