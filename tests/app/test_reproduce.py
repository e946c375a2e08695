"""``python -m tbz_drake.app.reproduce``: the paper's experiment with the paper's controller."""

from tbz_drake.app import reproduce
from tbz_drake.controllers.tbz import NoRefine
from tbz_drake.scenario import load_scenario


def test_the_reproduction_runs_the_papers_controller_and_writes_its_figures(tmp_path, capsys):
    # exactly the paper's controller
    assert isinstance(load_scenario(reproduce.PAPER).controller.refine, NoRefine)
    reproduce.main(["--out", str(tmp_path)])
    printed = capsys.readouterr().out
    assert "converged: True" in printed
    assert (tmp_path / "fig3_rotation_error.png").stat().st_size > 0
