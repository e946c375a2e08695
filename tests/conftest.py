"""Shared test helpers: scenarios from inline YAML, quiet runs, the ``slow`` marker, and the
``alone`` marker.

``pytest -m "not slow"`` skips the multi-minute rendered runs (about a minute of the suite's
time each); ``make test`` runs everything, on two worker processes (pytest-xdist, ``-n 2``). A
test marked ``alone`` (the real-time runs over LCM, which load both cores themselves) runs with
no other test beside it: every test holds a shared lock on a file, an ``alone`` test an
exclusive one, and a turnstile lets the exclusive one in. ``synthetic.py`` beside this file has
the ground truth of the math tests (random cameras, planes and poses)."""

import contextlib
import fcntl
import os
import shutil
import subprocess
import tempfile
import warnings

import pytest

from tbz_drake.scenario import load_scenario
from tbz_drake.simulation import simulate

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
DIAGRAMS = ROOT / "diagrams"


#: The lock files of the ``alone`` marker: one per run of the suite (its workers share it).
_RUN = os.getppid() if os.environ.get("PYTEST_XDIST_WORKER") else os.getpid()
_LOCKS = os.path.join(tempfile.gettempdir(), f"tbz_drake_tests_{_RUN}")


@contextlib.contextmanager
def _locked(name, mode):
    with open(f"{_LOCKS}.{name}", "a") as handle:
        fcntl.flock(handle, mode)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


@pytest.fixture(autouse=True)
def _alone_or_beside_others(request):
    """An ``alone`` test waits for every other test to finish and keeps the others out while
    it runs; the others run side by side (a shared lock each)."""
    if request.node.get_closest_marker("alone"):
        with _locked("turnstile", fcntl.LOCK_EX), _locked("main", fcntl.LOCK_EX):
            yield
    else:
        with _locked("turnstile", fcntl.LOCK_EX):
            pass
        with _locked("main", fcntl.LOCK_SH):
            yield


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
    """:func:`tbz_drake.simulation.simulate` with its calibration warnings silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(scenario=scenario, **kwargs)


@pytest.fixture(scope="session")
def default_run():
    """The default teach-by-zooming run's results (shared by the tests that only read it)."""
    return run_quietly(load_scenario())
