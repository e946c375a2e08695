"""Shared test helpers: scenarios from inline YAML, quiet runs, and the ``slow`` marker.

``pytest -m "not slow"`` skips the multi-minute rendered runs (about a minute of the suite's
time each); ``make test`` runs everything. ``synthetic.py`` beside this file has the ground
truth of the math tests (random cameras, planes and poses)."""

import shutil
import subprocess
import warnings

import pytest

from tbz_drake.app.run import run
from tbz_drake.scenario import load_scenario

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
DIAGRAMS = ROOT / "diagrams"


def copy_of_the_project(destination):
    """The checkout's tracked files, copied into ``destination``, as a repository of their own
    (so that a test may add files, build or install without touching the checkout)."""
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                            check=True).stdout.split()
    for name in listed:
        target = destination / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)
    for command in (["init", "-q"], ["add", "-A"]):
        subprocess.run(["git", *command], cwd=destination, check=True, capture_output=True)
    return destination


def scenario_of(text=None, path=None):
    """The scenario of a file in ``diagrams/`` (or a path) and inline YAML."""
    if path is not None and not str(path).startswith("/"):
        path = DIAGRAMS / path
    return load_scenario(path, text)


def run_quietly(scenario, **kwargs):
    """:func:`tbz_drake.app.run.run` with its calibration warnings silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run(scenario=scenario, **kwargs)


@pytest.fixture(scope="session")
def default_run():
    """The default teach-by-zooming run's results (shared by the tests that only read it)."""
    return run_quietly(load_scenario())
