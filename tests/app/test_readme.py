"""The README's Python examples run as written, and do what the README says."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[2] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def run_block(marker, monkeypatch):
    (block,) = [b for b in BLOCKS if marker in b]
    monkeypatch.chdir(README.parent)
    namespace = {}
    exec(compile(block, "README.md", "exec"), namespace)
    return namespace


def test_the_build_and_change_a_gain_example(monkeypatch, capsys):
    namespace = run_block("scenario.gains.lambda_w = 2.0", monkeypatch)
    out = capsys.readouterr().out
    value = float(re.search(r"\|e_w\| = (\S+) rad after 8 s", out).group(1))
    assert value < 1e-4  # twice the gain: converged well within 8 s
    assert namespace["built"].diagram.HasSubsystemNamed("rotation_controller")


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
    markers = ("scenario.gains.lambda_w = 2.0", "add_tbz_controller(", "ctrl.step(p, p_star)")
    assert len(BLOCKS) == len(markers)
    assert all(sum(m in b for b in BLOCKS) == 1 for m in markers)
