"""Sphinx configuration of the flexbvp documentation site.

Build it with ``python -m sphinx -W -b html docs docs/_build/html`` (the ``docs`` extra:
``pip install ".[docs]"``). The pages are MyST Markdown; the API reference is rendered from the
numpydoc docstrings, the CLI reference from :func:`flexbvp.cli.build_parser`, and the gallery's
scripts (``docs/gallery/``) are executed on every build, so an example that breaks fails it.
"""

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
# the package of this checkout, also when it is not installed
sys.path.insert(0, str(DOCS.parent))
# this site's own extension modules (the gallery's figure scraper)
sys.path.insert(0, str(DOCS / "_ext"))
# figures are drawn off-screen, also by the gallery's scripts
os.environ.setdefault("MPLBACKEND", "Agg")

import flexbvp  # noqa: E402

project = "flexbvp"
author = "the flexbvp developers"
copyright = "the flexbvp developers"
release = flexbvp.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinxarg.ext",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "README.md", "gallery/README.rst", "auto_gallery/*.ipynb"]

# MyST: headings get anchors, so that "page.md#section" links resolve
myst_heading_anchors = 3

html_theme = "alabaster"
html_title = f"flexbvp {release}"
html_static_path = []
# room for the gallery's code lines (up to 100 characters) beside the sidebar
html_theme_options = {"page_width": "1240px", "sidebar_width": "240px"}

# The gallery: every script of docs/gallery/ is run (a failing one stops the build with an error)
# and becomes a page of docs/auto_gallery/ with its output and figures. A fresh checkout runs
# them all; a local rebuild reruns only the scripts changed since (sphinx-gallery's MD5 check).
# The scripts solve with the code cache that FLEXBVP_CACHE_DIR names (CI sets a private one).
sphinx_gallery_conf = {
    "examples_dirs": "gallery",
    "gallery_dirs": "auto_gallery",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py",
    "within_subsection_order": "FileNameSortKey",
    # flexbvp's own figures first: pyplot's, once closed by its scraper, look like them
    "image_scrapers": ("flexbvp_figures.scrape", "matplotlib"),
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "remove_config_comments": True,
    "download_all_examples": False,
    "plot_gallery": "True",
    "show_memory": False,
    "capture_repr": (),
    "min_reported_time": 1,
}

# numpydoc: the API pages list a class's members through autodoc, not a second table
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"
