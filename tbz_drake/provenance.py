"""What a run or a sweep records about itself: the resolved scenario, the code and the
libraries that ran it, and the command line.

Everything here but the command line is the same for the same scenario on the same code, so
``results.json`` stays byte-identical between reruns except for ``provenance.command`` (and
``timing.json``).
"""

import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

import tbz_drake
from tbz_drake.scenario import dump_scenario

CHECKOUT = Path(tbz_drake.__file__).resolve().parents[1]


def git_commit():
    """``(commit, dirty)`` of the checkout the package runs from, or ``(None, None)`` when it is
    not a git checkout (an installed package)."""
    if not (CHECKOUT / ".git").exists():
        return None, None
    try:
        head = subprocess.run(["git", "-C", str(CHECKOUT), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=True).stdout
        status = subprocess.run(["git", "-C", str(CHECKOUT), "status", "--porcelain",
                                 "--untracked-files=no"], capture_output=True, text=True,
                                timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None, None
    return head.strip(), bool(status.strip())


def provenance(scenario, command=None):
    """The provenance of a run of ``scenario``: ``scenario_yaml`` (every field, which
    ``tbz-drake run`` reads back to the same scenario), ``version``, ``git_commit`` and
    ``git_dirty`` (from a checkout), the ``drake`` and ``numpy`` versions, the pixel noise's
    ``seed``, and the ``command`` line (``sys.argv`` unless given)."""
    commit, dirty = git_commit()
    return {"scenario_yaml": dump_scenario(scenario), "version": tbz_drake.__version__,
            "git_commit": commit, "git_dirty": dirty, "drake": metadata.version("drake"),
            "numpy": np.__version__, "seed": getattr(scenario.camera, "seed", None),
            "command": list(sys.argv if command is None else command)}
