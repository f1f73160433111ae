"""Sphinx configuration of washfit's manual.

Build: ``.venv/bin/python -m sphinx -W --keep-going -b html docs docs/_build/html`` (``.ci/run``
does, with warnings as errors). The pages are MyST Markdown; the API reference is drawn from the
numpydoc docstrings. Three folders are generated here at every build and ignored by git:

- ``docs/api/``: the API reference, one section per stage package in the order of
  ``washfit.STAGES`` (the same list ``docs/architecture.md``'s table is drawn from), each listing
  the package and its public modules (names without a leading underscore);
- ``docs/studies/``: the study pages, copies of ``reports/*.md`` and the images beside them, so
  that whatever reports/ holds is in the manual without naming a file here;
- ``docs/auto_examples/``: the gallery, sphinx-gallery's pages of the scripts in
  ``docs/examples/``, each run with its figures.
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))

import washfit

project = "washfit"
author = "the washfit authors"
copyright = "the washfit authors"
release = version = washfit.__version__

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx_gallery.gen_gallery",
]
# No intersphinx: the build must work offline.

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "_ext", "_templates", "examples", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]

# MyST: anchors for headings down to ###, so [text](page.md#a-heading) links resolve (and are
# checked by -W).
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]

# API reference: numpydoc parses the docstrings; a class's members are documented by autodoc
# itself, not listed again by numpydoc; no validation (the docstrings' own checks are ruff's).
autosummary_generate = True
autodoc_member_order = "bysource"
# Each module documents what it defines (a package's re-exports are documented where they are
# defined, once), in source order.
autodoc_default_options = {"members": True, "ignore-module-all": True}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False

# The gallery: docs/examples/plot_*.py are run at every build (a script that fails fails the
# build) and written with their figures and output into docs/auto_examples/ (ignored by git).
# _shared.py analyses the example campaign once for the examples that need it.
sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"(__init__|_shared)\.py",
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_signature": False,
    "write_computation_times": True,
}

html_theme = "pydata_sphinx_theme"
html_title = f"washfit {release}"
html_static_path = ["_static"]
html_theme_options = {
    "header_links_before_dropdown": 7,
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_show_sourcelink = False


# --- generated pages -------------------------------------------------------------------------

API = DOCS / "api"
STUDIES = DOCS / "studies"
REPORTS = ROOT / "reports"


def _public_modules(stage):
    """The package of one stage and its public modules, as dotted names, sorted."""
    folder = ROOT / "washfit" / stage
    names = [f"washfit.{stage}"]
    for path in sorted(folder.glob("*.py")):
        if not path.name.startswith("_"):
            names.append(f"washfit.{stage}.{path.stem}")
    for path in sorted(folder.glob("*/__init__.py")):
        if not path.parent.name.startswith("_"):
            names.append(f"washfit.{stage}.{path.parent.name}")
    return names


def write_api(folder=API):
    """Write the API reference's index (reStructuredText: autosummary's generator reads it)."""
    lines = [
        "API reference",
        "=============",
        "",
        "The public modules of each stage package, lowest stage first (``washfit.STAGES``;",
        "a package imports only from the ones above it: :doc:`../architecture`). Each page is",
        "the module's docstrings: numpydoc sections, units in square brackets.",
        "",
        ".. autosummary::",
        "   :toctree: generated",
        "",
        "   washfit",
        "",
    ]
    for i, (stage, job) in enumerate(washfit.STAGES, 1):
        title = f"{i}. ``washfit.{stage}``"
        lines += [title, "-" * len(title), "", job[0].upper() + job[1:] + ".", ""]
        lines += [".. autosummary::", "   :toctree: generated", ""]
        lines += [f"   {name}" for name in _public_modules(stage)]
        lines.append("")
    folder.mkdir(exist_ok=True)
    _write_if_changed(folder / "index.rst", "\n".join(lines))


#: HTML tags a report may mean as HTML; any other <word> is text (the reports write <M> for the
#: mean plowed mass ⟨M⟩, which Markdown would take for an unknown tag and drop).
_HTML_TAGS = {"a", "b", "br", "code", "details", "em", "i", "img", "p", "sub", "summary", "sup"}
_TAG = re.compile(r"<(/?)([A-Za-z][\w-]*)([^<>]*)>")
_CODE = re.compile(r"(`+)(?:.+?)\1")


def _escape_text_tags(line):
    """`line` with <word> that is no HTML tag written as text, code spans left alone."""

    def text(part):
        def sub(m):
            return m[0] if m[2].lower() in _HTML_TAGS else f"&lt;{m[0][1:-1]}&gt;"

        return _TAG.sub(sub, part)

    out, end = [], 0
    for m in _CODE.finditer(line):
        out += [text(line[end : m.start()]), m[0]]
        end = m.end()
    return "".join(out + [text(line[end:])])


def _study_page(path):
    """A report's Markdown as a manual page, titled with its file name.

    Reports of one benchmark share their first heading (several are "washfit bench scale") and
    some open with a paragraph-long one or none: the file name tells them apart in the
    navigation, and the first heading's words open the page instead.
    """
    lines, fenced = [], False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
        lines.append(line if fenced else _escape_text_tags(line))
    first, rest = (lines[0], lines[1:]) if lines else ("", [])
    if first.startswith("# "):
        return "\n".join([f"# {path.stem}", "", f"**{first[2:].strip()}**", *rest, ""])
    return "\n".join([f"# {path.stem}", "", *lines, ""])


def write_studies(source=REPORTS, folder=STUDIES):
    """Copy reports/*.md (as pages), the images beside them and the files they link into
    ``docs/studies/``; files no longer in reports/ are removed from it."""
    folder.mkdir(exist_ok=True)
    wanted = {}
    for path in sorted(source.glob("*.md")):
        text = _study_page(path)
        _write_if_changed(folder / path.name, text)
        wanted[path.name] = None
        # The raw tables a page links (*.json, *.csv beside it) go with it, as downloads.
        for target in re.findall(r"\]\(([^)#\s:]+)\)", text):
            if ".." not in Path(target).parts and (source / target).is_file():
                wanted[target] = source / target
    for pattern in ("*.png", "*.svg"):
        wanted.update({p.name: p for p in source.glob(pattern)})
    for name, src in wanted.items():
        dst = folder / name
        if src is not None and (
            not dst.is_file()
            or (dst.stat().st_mtime, dst.stat().st_size)
            != (src.stat().st_mtime, src.stat().st_size)
        ):
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
    for path in sorted(folder.rglob("*"), reverse=True):
        rel = path.relative_to(folder).as_posix()
        if path.is_file() and rel not in wanted:
            path.unlink()
        elif path.is_dir() and not any(path.iterdir()):
            path.rmdir()


def _write_if_changed(path, text):
    # Unchanged pages keep their time stamp, so an incremental build does not reread them.
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


write_api()
write_studies()


# --- docstrings --------------------------------------------------------------------------------

#: Inline literals and roles, inside which a bar stays as written.
_LITERAL = re.compile(r"(``.+?``|:[\w:+-]+:`[^`]*`|`[^`]*`_{0,2})")
_BAR = re.compile(r"(?<!\\)\|")


def escape_bars(app, what, name, obj, options, lines):
    """Escape ``|`` in docstring text: washfit writes |H| for a modulus, never a reST substitution.

    Runs after numpydoc (on the reST it made); literal blocks (after ``::``), doctest lines,
    grid tables and line blocks are left as they are.
    """
    block = None  # the indent of the paragraph that opened a literal block
    for i, line in enumerate(lines):
        text = line.lstrip()
        indent = len(line) - len(text)
        if block is not None:
            if not text or indent > block:
                continue
            block = None
        if text.startswith((">>>", "... ", "+-", "+=", "| ")):
            continue
        if "|" in line:
            parts = _LITERAL.split(line)
            lines[i] = "".join(p if j % 2 else _BAR.sub(r"\\|", p) for j, p in enumerate(parts))
        if line.rstrip().endswith("::"):
            block = indent


def setup(app):
    """Connect :func:`escape_bars` after numpydoc's own docstring processing (priority 500)."""
    app.connect("autodoc-process-docstring", escape_bars, priority=600)
    return {"parallel_read_safe": True}
