"""The Python examples of the README and the documentation pages run as written, and do what
the text says."""

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
# docs/extending.md's examples are files of a new controller: tests/test_extending.py runs them.
SOURCES = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").glob("*.md")
                                       if p.name != "extending.md")]
BLOCKS = [(source, block) for source in SOURCES
          for block in re.findall(r"```python\n(.*?)```", source.read_text(), flags=re.S)]


def run_block(marker, monkeypatch):
    """Run the example with ``marker``; where it is on two pages, they must be the same."""
    found = [(s, b) for s, b in BLOCKS if marker in b]
    assert found and len({b for _, b in found}) == 1, [str(s) for s, _ in found]
    source, block = found[0]
    monkeypatch.chdir(ROOT)  # the examples' paths are relative to the repository
    namespace = {}
    exec(compile(block, str(source.relative_to(ROOT)), "exec"), namespace)
    return namespace


def test_the_build_and_change_a_gain_example(monkeypatch, capsys):
    namespace = run_block("gains: {lambda_w: 2.0}", monkeypatch)
    out = capsys.readouterr().out
    value = float(re.search(r"\|e_w\| = (\S+) rad after 8 s", out).group(1))
    assert value < 1e-4  # twice the gain: converged well within 8 s
    assert namespace["built"].controller.diagram.HasSubsystemNamed("rotation_controller")
    assert namespace["scenario"].controller.gains.lambda_w == 2.0


def test_the_own_plant_example_builds_a_loop_that_holds_its_taught_pose(monkeypatch):
    from pydrake.systems.analysis import Simulator

    namespace = run_block("add_tbz_controller(", monkeypatch)
    diagram, plant, arm = namespace["diagram"], namespace["plant"], namespace["arm"]
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyContextFromRoot(context), arm, namespace["q0"])
    simulator.AdvanceTo(1.0)
    q = plant.GetPositions(plant.GetMyContextFromRoot(context), arm)
    assert np.abs(q - namespace["q0"]).max() < 1e-3


def test_the_one_tick_example(monkeypatch, capsys):
    run_block("ctrl.step(p, p_star)", monkeypatch)
    assert capsys.readouterr().out.startswith("ok ")


def test_every_python_block_is_covered():
    markers = ("gains: {lambda_w: 2.0}", "add_tbz_controller(", "ctrl.step(p, p_star)")
    # Every example is one of the three that the tests above run, and the README has one.
    assert all(sum(m in b for m in markers) == 1 for _, b in BLOCKS)
    assert {m for m in markers for _, b in BLOCKS if m in b} == set(markers)
    assert any(s.name == "README.md" for s, _ in BLOCKS)
