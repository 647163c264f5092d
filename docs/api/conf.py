"""Sphinx configuration of the tmrac API reference (``bash docs/build.sh``).

The build needs nothing but the installed packages: no intersphinx inventories, the built-in
``alabaster`` theme. (Math is typeset by MathJax, which the browser loads when a page is viewed.)
"""

import os

from sphinx.util import logging

import tmrac

project = "tmrac"
author = "tmrac developers"
release = tmrac.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
]

root_doc = "index"
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path = []
html_show_sourcelink = False

# Every broken cross-reference is a warning (and, with -W, an error).
nitpicky = True

autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc "Parameters" sections carry the types

# numpydoc: the class docstrings list their attributes themselves ("Attributes" sections and
# the Notes of the controllers); an automatic members table would repeat every dataclass field
# and every C++ property, most of which have no docstring of their own.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
# numpydoc's docstring validation, limited to what is wrong rather than missing:
# PR02, a documented parameter the signature does not have (a section that swallowed the next
# heading, a renamed argument); GL08, an object on these pages without a docstring. Not the
# style checks (summary grammar, See Also, Examples: ~400 findings that say nothing false),
# nor PR01 "parameter not documented" yet (~40: dataclass fields documented as Attributes,
# small helpers). TMRAC_NUMPYDOC_CHECKS (comma-separated codes, or "all") overrides the set.
_checks = os.environ.get("TMRAC_NUMPYDOC_CHECKS", "GL08,PR02")
numpydoc_validation_checks = set(_checks.split(",")) - {""}


# pybind11 writes a typed signature as the first docstring line of every C++ function
# ("step(self: tmrac._core.StateFeedbackTMRAC, x: object, r: typing.SupportsFloat | ...)").
# Its annotations name private and numpy.typing classes that have no page here (each a broken
# reference under nitpicky), and the numpydoc sections document the types anyway: keep the
# parameter names and defaults only, as for the Python functions.
def _top_level(text, separators):
    """(index, char) of each of separators in text outside brackets and quotes."""
    depth, quote = 0, None
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch in separators and depth == 0:
            yield i, ch


def _bare_parameter(param):
    """Turn ``name: annotation = default`` into ``name=default``."""
    cuts = dict((ch, i) for i, ch in reversed(list(_top_level(param, ":="))))
    name = param[: min(cuts.values(), default=len(param))].strip()
    return f"{name}={param[cuts['='] + 1 :].strip()}" if "=" in cuts else name


def _strip_pybind11_annotations(app, what, name, obj, options, signature, return_annotation):
    if signature is None or not name.startswith("tmrac."):
        return None
    if type(obj).__name__ not in ("builtin_function_or_method", "instancemethod"):
        return None
    inner = signature.strip()[1:-1]
    commas = [i for i, _ in _top_level(inner, ",")]
    pieces = [inner[a + 1 : b] for a, b in zip([-1, *commas], [*commas, len(inner)])]
    params = [_bare_parameter(p) for p in pieces if p.strip()]
    params = [p for p in params if p != "self"]
    return f"({', '.join(params)})", None


# A docstring in tmrac.examples (or any submodule) may name a top-level class or function
# briefly, :meth:`SimulationResult.summary`, as the package's own code does; the pages document
# those as tmrac.X, so try that before calling the reference broken.
def _resolve_top_level(app, env, node, contnode):
    target = node.get("reftarget", "")
    if node.get("refdomain") != "py" or target.startswith("tmrac."):
        return None
    if target.split(".")[0] not in tmrac.__all__:
        return None
    return env.get_domain("py").resolve_xref(
        env, node["refdoc"], app.builder, node["reftype"], f"tmrac.{target}", node, contnode
    )


# The reference covers the public API: a name added to tmrac.__all__ without a page is a warning.
def _check_public_api(app, env):
    py = env.get_domain("py")
    documented = set(py.objects) | set(py.modules)
    for name in sorted(set(tmrac.__all__) - {"__version__"}):
        if f"tmrac.{name}" not in documented:
            logging.getLogger(__name__).warning(
                "tmrac.%s is in tmrac.__all__ but not in the API reference", name
            )


def setup(app):
    app.connect("autodoc-process-signature", _strip_pybind11_annotations)
    app.connect("env-check-consistency", _check_public_api)
    app.connect("missing-reference", _resolve_top_level)
