"""Sphinx configuration of the hqp documentation (``sphinx-build -W -b html docs <out>``)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import hqp  # noqa: E402

project = "hqp"
author = "hqp developers"
release = hqp.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

# Google-style docstrings, read by napoleon.
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": False}
autosummary_generate = False

myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
# The decisions and the benchmark reports are written for GitHub: their
# heading levels skip (a report's ### under a #) and they link files of the
# repository that are not pages of this site.
suppress_warnings = ["myst.header", "myst.xref_missing"]

# Cross-references to types that are not documented here (numpy, pinocchio)
# stay plain text instead of failing the build.
nitpicky = False

html_theme = "alabaster"
html_title = f"hqp {release}"
