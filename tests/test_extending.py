"""docs/extending.md holds: each walkthrough's three new files (a controller, a camera, an arm),
written into a temporary copy of the project, are found by the package there, and their test
passes in a fresh interpreter, with the scenario, builder and layer tests beside them: no other
file needed an edit. The checkout itself is never written."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import copy_of_the_project

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "extending.md"
#: The tests that must pass with the new files in place, besides the new test itself.
ALONGSIDE = ["tests/test_scenario.py", "tests/test_builder.py", "tests/test_layers.py"]


def walkthroughs():
    """``{section title: {path: text}}`` of the page's sections whose blocks are files."""
    out = {}
    for section in re.split(r"^## ", PAGE.read_text(), flags=re.M)[1:]:
        title = section.partition("\n")[0].strip()
        files = {}
        for block in re.findall(r"```python\n(.*?)```", section, flags=re.S):
            first, _, rest = block.partition("\n")
            assert first.startswith("# "), first
            files[first[2:].strip()] = rest.lstrip("\n")
        if files:
            out[title] = files
    return out


def test_the_page_has_a_controller_a_camera_and_an_arm_walkthrough():
    found = walkthroughs()
    assert set(found) == {"A controller in three files", "A camera model in three files",
                          "An arm in three files"}
    for files in found.values():
        assert [Path(p).parts[0] for p in files] == ["tbz_drake", "tbz_drake", "tests"]
        assert not any((ROOT / p).exists() for p in files)


@pytest.mark.slow  # about 45 s: the scenario, builder and layer tests run in the copy
def test_the_walkthroughs_are_three_new_files_each_and_no_other_edit(tmp_path):
    """Every walkthrough's files at once, in one copy: each new type is found beside the
    others, its test passes, and so do the tests that list the known types."""
    copy = copy_of_the_project(tmp_path / "project")
    tests = []
    for files in walkthroughs().values():
        for name, text in files.items():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            (copy / name).write_text(text)
        tests += [name for name in files if name.startswith("tests/")]
    env = {**os.environ, "PYTHONPATH": str(copy)}  # the copy's package, not the checkout's
    done = subprocess.run([sys.executable, "-m", "pytest", "-o", "addopts=", "-q", "-p",
                           "no:cacheprovider", "-m", "not slow", *tests, *ALONGSIDE],
                          capture_output=True, text=True, cwd=copy, env=env, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert " failed" not in done.stdout and " passed" in done.stdout
    probe = subprocess.run([sys.executable, "-c", "import tbz_drake; print(tbz_drake.__file__)"],
                           capture_output=True, text=True, cwd=copy, env=env, check=True)
    assert Path(probe.stdout.strip()).is_relative_to(copy)
