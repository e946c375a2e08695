"""Many features, some hidden: with more than 4 the loop drops the hidden ones and goes on with
the visible ones, in every controller, and takes each back when it returns."""

import numpy as np
import pytest

from synthetic import plane_scene
from tbz_drake.app.run import run
from tbz_drake.control.visibility import select_visible
from tbz_drake.scenario import load_scenario

MANY = "diagrams/many_features.yaml"
#: Markers 1, 5 and 9 hidden over 1.5-3 s (point 1 among them) and 2-4 over 2-2.6 s: 13, then
#: 10 of the 16 visible.
FAULTS = ("feature_faults: [{marker: 1, start: 1.5, end: 3.0}, {marker: 5, start: 1.5, end: 3.0},"
          " {marker: 9, start: 1.5, end: 3.0}, {marker: 2, start: 2.0, end: 2.6},"
          " {marker: 3, start: 2.0, end: 2.6}, {marker: 4, start: 2.0, end: 2.6}]")


def test_the_visible_features_and_a_predicted_point_1():
    scene = plane_scene(np.random.default_rng(3), n_points=12)
    p, p_star = scene.p_C, scene.p_D
    valid = np.ones(12)
    rows, p_use, p_star_use = select_visible(p, p_star, valid)
    assert list(rows) == list(range(12)) and p_use is p
    valid[[3, 7]] = 0.0
    rows, p_use, _ = select_visible(p, p_star, valid)
    assert 3 not in rows and 7 not in rows and rows[0] == 0 and len(rows) == 10
    np.testing.assert_array_equal(p_use, p[rows])
    valid[0] = 0.0  # point 1 hidden: predicted from the others' homography, exactly here
    rows, p_use, p_star_use = select_visible(p, p_star, valid)
    assert rows[0] == 0 and len(rows) == 10
    np.testing.assert_allclose(p_use[0], p[0], atol=1e-6)
    np.testing.assert_array_equal(p_star_use, p_star[rows])
    assert select_visible(p, p_star, np.r_[np.ones(3), np.zeros(9)]) is None
    line = np.column_stack([np.linspace(100, 400, 12), np.linspace(50, 300, 12)])
    with pytest.raises(ValueError):
        select_visible(line, line + 1.0, np.r_[0.0, np.ones(11)])


@pytest.mark.parametrize("mode, controller", [("tbz", "tbz"), ("tbz", "ibvs"), ("tbs", "tbz")])
def test_the_loop_goes_on_through_an_occlusion_and_converges(mode, controller):
    s = load_scenario(MANY, text=f"mode: {mode}\nduration: 15.0\ncontroller: {controller}\n"
                                 f"{FAULTS}")
    r = run(scenario=s)
    t, in_use = np.asarray(r["t"]), np.asarray(r["features_in_use"])
    assert list(r["intervals"]) == ["waiting_for_desired_image"]  # never lost, never degenerate
    assert set(in_use[(t > 1.6) & (t < 1.95)]) == {13}
    assert set(in_use[(t > 2.1) & (t < 2.55)]) == {10}
    assert set(in_use[t > 3.1]) == {16}  # every feature back in use
    assert r["final"]["converged"], r["final"]["verdict"]
    assert r["final"]["status"] == "ok"


def test_with_four_features_a_hidden_one_still_stops_the_arm():
    r = run(scenario=load_scenario(text="duration: 3.0\nfeature_faults: [{marker: 2, start: 1.5,"
                                        " end: 2.0}]"))
    assert "features_lost" in r["intervals"]
    t, in_use = np.asarray(r["t"]), np.asarray(r["features_in_use"])
    assert set(in_use[(t > 1.6) & (t < 1.95)]) == {0}


def test_what_a_tick_runs_on():
    from tbz_drake.control.visibility import features_for_tick

    scene = plane_scene(np.random.default_rng(5), n_points=8)
    p, p_star = scene.p_C, scene.p_D
    rows, _, _ = features_for_tick(p[:4], p_star[:4], np.ones(4))
    assert list(rows) == [0, 1, 2, 3]
    assert features_for_tick(p[:4], p_star[:4], [1, 1, 0, 1]) == "features_lost"
    assert len(features_for_tick(p, p_star, [1, 1, 0, 1, 1, 1, 0, 1])[0]) == 6
    assert features_for_tick(p, p_star, [1, 1, 1, 0, 0, 0, 0, 0]) == "features_lost"
    line = np.column_stack([np.linspace(100, 400, 8), np.linspace(50, 300, 8)])
    assert features_for_tick(line, line + 1.0, [0, 1, 1, 1, 1, 1, 1, 1]) == "degenerate"
