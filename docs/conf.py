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
    "myst_parser",  # the pages, in MyST Markdown
    "myst_nb",  # the notebooks of tutorials/, executed at every build
    "sphinx.ext.autodoc",
    "numpydoc",
    "pydrake_system",
    "scenario_reference",
    "module_reference",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "sweeps", "optical_axis_rotation", "reproduction/*.json",
                    "jupyter_execute", "**.ipynb_checkpoints"]

# The tutorial runs at every build (a few tens of seconds); an error in a cell fails the build.
nb_execution_mode = "force"
nb_execution_timeout = 600
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

# The build runs the tutorial in its own kernel spec (docs/_ext/kernels/tbz-docs): the project's
# Python, with the kernel's log at ERROR, so that ipykernel's note that a kernel on localhost
# TCP is unencrypted does not read as a warning of the build. The notebook itself names the
# usual python3 kernel.
import os  # noqa: E402

os.environ["JUPYTER_PATH"] = os.pathsep.join(
    p for p in (str(HERE / "_ext"), os.environ.get("JUPYTER_PATH", "")) if p)
nb_kernel_rgx_aliases = {"python3": "tbz-docs"}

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

# jupyter-cache logs "Executing notebook with kernel ..." at INFO on stderr; keep the build quiet.
import logging  # noqa: E402

logging.getLogger("traitlets").setLevel(logging.WARNING)
