"""Sphinx configuration of the tbz_drake documentation site (``make docs``)."""

import sys
import warnings
from pathlib import Path

# numpydoc parses the docstrings of pydrake classes that our signatures mention, and Drake's
# own docstrings use section titles numpydoc does not know ("Building Large Diagrams").
warnings.filterwarnings("ignore", message="Unknown section", category=UserWarning,
                        module="numpydoc")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent))

project = "tbz_drake"
author = "the tbz_drake developers"
copyright = "2026, the tbz_drake developers"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "numpydoc",
    "pydrake_system",
    "scenario_reference",
    "module_reference",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "sweeps", "optical_axis_rotation", "reproduction/*.json"]

myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]

autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_validation_checks = set()

html_theme = "furo"
html_title = "tbz_drake"
html_static_path = ["_static"]
html_css_files = ["pydrake_system.css"]
