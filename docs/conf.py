"""Sphinx configuration for the confine-env documentation (furo theme, MyST markdown).

Build: ``sphinx-build -W --keep-going -b html docs docs/_build/html`` (``pip install -e ".[docs]"``).
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))  # the packages, importable without an install
sys.path.insert(0, str(DOCS / "_ext"))

import confine_env  # noqa: E402

project = "confine-env"
author = "confine-env developers"
copyright = "confine-env developers"
release = version = confine_env.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",  # the Google-style Args: / Attributes: sections
    "confine_docs",  # docs/_ext: docstring specs as pages, links to the notes on the paper
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "_templates"]
templates_path = ["_templates"]

myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3

autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_use_ivar = True  # dataclass fields as a field list, not as duplicate attribute entries
autodoc_mock_imports = ["ray"]  # the Ray path has its own venv; its modules import ray lazily anyway

html_theme = "furo"
html_title = f"confine-env {release}"
