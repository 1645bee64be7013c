"""Sphinx configuration: the user guide (the Markdown pages of docs/) and the API reference built from the docstrings.

Build: ``bash scripts/docs.sh`` (warnings are errors; internal links and references are checked).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sgpo_sb3.version import __version__

project = "sgpo"
author = "the sgpo developers"
release = version = __version__
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.viewcode"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "results/**/cells", "results/paths/*/*"]  # the last: generated tables, pages of results/paths
myst_heading_anchors = 4
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_typehints = "description"
autodoc_inherit_docstrings = False  # Gymnasium's and SB3's own docstrings are theirs to format
autodoc_member_order = "bysource"
html_theme = "alabaster"
# Links to folders and to files outside docs/ are for GitHub's rendering, where they resolve (tests/test_docs.py checks
# every relative link of the README and docs); Sphinx cannot make pages of them.
suppress_warnings = ["myst.xref_missing"]
html_title = f"sgpo {release}"
