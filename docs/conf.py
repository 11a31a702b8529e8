"""Sphinx configuration of the fdi documentation (``make docs``; output docs/_build/html)."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE / "_ext"), str(HERE.parent)]

from fdi_cli import __version__  # noqa: E402

project = "fdi"
author = "the fdi authors"
copyright = "the fdi authors"
release = version = __version__

extensions = ["fdi_docs"]
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_theme_options = {"description": "A design workbench for model-based fault diagnosis", "page_width": "1100px"}
highlight_language = "none"
nitpicky = True
