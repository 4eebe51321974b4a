"""Sphinx configuration of projctl's API reference (built from the docstrings).

Build it with ``python -m sphinx -b html docs/api build/api`` (the ``docs`` extra brings
Sphinx); the HTML is not committed. ``tests/test_docs.py`` builds it with warnings as errors.
"""

from importlib.metadata import version as _version

project = "projctl"
release = _version("projctl")
version = release
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax", "sphinx.ext.viewcode"]
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
autodoc_default_options = {"members": True, "member-order": "bysource", "show-inheritance": True}
autodoc_typehints = "description"
autodoc_typehints_format = "short"
# Names are documented where they are defined; the packages' re-exports point there.
autodoc_inherit_docstrings = True
nitpicky = False
html_theme = "alabaster"
html_title = f"projctl {release} API"
exclude_patterns = ["_build"]


import re  # noqa: E402

_SECTION = re.compile(r"^(\s*)(Args|Arguments|Attributes|Returns|Raises|Yields)\s*\((.+)\):\s*$")
_LITERAL = re.compile(r"(``.+?``|`[^`]+`)")
_STAR = re.compile(r"(?<=[(,\s])\*(?=[,)\s])")


def _plain_math(app, what, name, obj, options, lines):
    """projctl's docstrings write math in plain text: |x| is an absolute value, not an RST
    substitution, and a section head may carry its units, "Attributes ([s], [rad]):". Before
    napoleon reads them, the units move to a line of their own and the bars and lone stars
    outside literals are escaped."""
    out: list[str] = []
    for line in lines:
        m = _SECTION.match(line)
        if m:
            out += [f"{m.group(1)}({m.group(3)})", "", f"{m.group(1)}{m.group(2)}:"]
            continue
        parts = _LITERAL.split(line)
        for i in range(0, len(parts), 2):  # the even parts lie outside literals and roles
            parts[i] = _STAR.sub(r"\\*", parts[i].replace("|", "\\|"))
        out.append("".join(parts))
    lines[:] = out


_KEPT: dict[int, list[str]] = {}


def _keep_prose(app, what, name, obj, options, lines):
    """An attribute's or a property's docstring is prose here ("The margin below which a step
    is near-singular: ..."); napoleon would read the text before its first colon as a type.
    The lines are kept before napoleon runs and put back after it (:func:`_put_back`)."""
    if what in ("attribute", "property", "data"):
        _KEPT[id(lines)] = list(lines)


def _put_back(app, what, name, obj, options, lines):
    kept = _KEPT.pop(id(lines), None)
    if kept is not None:
        lines[:] = kept


def setup(app):
    app.connect("autodoc-process-docstring", _plain_math, priority=100)  # before napoleon's (500)
    app.connect("autodoc-process-docstring", _keep_prose, priority=400)
    app.connect("autodoc-process-docstring", _put_back, priority=900)
