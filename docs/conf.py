"""Sphinx configuration of the mj-teleop documentation site (issue 31).

Build (offline; CI runs the same, .ci/run)::

    MUJOCO_GL=egl MPLBACKEND=Agg python -m sphinx -n -W --keep-going -b html docs docs/_build/html

``-n`` (nitpicky) makes every unresolved cross-reference a warning and ``-W`` every
warning an error.  The only references let through (``nitpick_ignore_regex``) are
to other projects' names, which no inventory resolves offline (no intersphinx).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))  # the project's own extension (mj_teleop_docs)

from mj_teleop.versions import VERSION  # noqa: E402

project = "mj-teleop"
author = "the mj-teleop authors"
copyright = "the mj-teleop authors, MIT licence"
release = VERSION
version = ".".join(VERSION.split(".")[:2])

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    # MathJax 3 served from the site itself (_static/mathjax), not from a CDN: the site
    # is built and read offline, and its equations render there too
    "sphinx-mathjax-offline",
    "sphinxcontrib.bibtex",
    "sphinx_gallery.gen_gallery",
    "mj_teleop_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = [
    "_build",
    "README.md",
    "README.rst",
    "**/README.md",
    # sphinx-gallery writes its timing table here; no toctree lists it
    "sg_execution_times.rst",
    "gallery/sg_execution_times.rst",
]
# autosummary/class.rst: a class page is its autoclass (members per autodoc_default_options);
# the default template also tables every inherited member (int.bit_length ...), undocumented
templates_path = ["_templates"]
# no typographic quotes or dashes: the pages and the CLI reference are full of flags
# (--set) and TOML strings that a reader copies; "--" must stay two hyphens
smartquotes = False

# --- MyST -------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "dollarmath", "amsmath", "deflist"]
myst_heading_anchors = 3  # [text](page.md#a-heading) links to a section

# --- autodoc, autosummary, napoleon --------------------------------------------
autodoc_default_options = {
    "members": True,
    "undoc-members": False,
    "private-members": False,
    "special-members": False,
    "show-inheritance": True,
}
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
# an alias that an annotation names unevaluated (``-> RowsFunction``): its documented home
autodoc_type_aliases = {"RowsFunction": "mj_teleop.analysis.RowsFunction"}
autodoc_preserve_defaults = True  # a default shows as written (STYLE.md constants by name)
autosummary_generate = True  # stub pages under reference/generated/, made each build
autosummary_imported_members = False
autosummary_ignore_module_all = False  # a module's members are its __all__
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
# Attributes: as :ivar: fields (a dataclass's fields are autodoc's members too: as
# attribute entries they would be described twice)
napoleon_use_ivar = True

# --- cross-references: nitpicky, offline ----------------------------------------
nitpicky = True
# Other projects' names: without intersphinx (the build is offline) nothing resolves
# them.  Each entry is a name the build meets (in the annotations autodoc renders); only
# names outside mj_teleop are here: a reference to one of the project's own names that
# does not resolve stays an error (fix the docstring, or document the name).
nitpick_ignore_regex = [
    # numpy: arrays, the polynomial and random generator types, the npz file;
    # "np.ndarray" as an annotation that autodoc could not evaluate writes it
    (r"py:class", r"(numpy|np)\.[\w.]+"),
    # the standard library's
    (r"py:class", r"pathlib\.Path|Path"),  # "Path": an annotation left unevaluated
    (r"py:class", r"collections\.abc\.(Callable|Iterable|Iterator|Mapping|Sequence)"),
    (r"py:class", r"concurrent\.futures\._base\.Executor"),
    (r"py:class", r"enum\.(IntEnum|IntFlag)"),
]

# --- bibliography -------------------------------------------------------------
bibtex_bibfiles = ["references.bib"]
bibtex_default_style = "plain"
bibtex_reference_style = "author_year"


# --- the gallery (examples/plot_*.py, executed at build time) -------------------
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "gallery",
    "filename_pattern": r"/plot_",  # only plot_*.py is executed
    # examples/pos_force/ is a package (an architecture a scene loads), not an example;
    # udp_peer.py is shown (a peer needs a second process), not executed
    "ignore_pattern": r"(__init__|/pos_force/.*)\.py",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    # each example starts from matplotlib's defaults (named, not a function: the
    # configuration stays picklable, so Sphinx caches it)
    "reset_modules": ("mj_teleop_docs.reset_matplotlib",),
    "reset_modules_order": "before",
    "plot_gallery": "True",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "show_memory": False,
    "min_reported_time": 1,
}



def _gallery_headers_rst_only(app, config):  # noqa: ARG001 (Sphinx's signature)
    """A gallery subfolder is a subsection when it has a GALLERY_HEADER or README in one of
    ``source_suffix``'s formats; Markdown is a page format here, not a gallery header's, so
    ``examples/pos_force/README.md`` (the package's own README) makes no subsection."""
    config.sphinx_gallery_conf["source_suffix"] = {".rst": "restructuredtext"}


def setup(app):
    app.connect("config-inited", _gallery_headers_rst_only, priority=20)  # after gallery's 10


# --- HTML ---------------------------------------------------------------------
html_theme = "furo"
html_title = f"mj-teleop {release}"
html_show_sourcelink = False
html_static_path = ["_static"]
html_css_files = ["mj_teleop.css"]
