"""What a tick runs on when features are hidden: the visible ones, and point 1 predicted from
their homography when it is among the hidden."""

import numpy as np
import pytest
from synthetic import plane_scene

from tbz_drake.control.visibility import features_for_tick, select_visible
from tbz_drake.signals import all_yes, count_yes, yes_flags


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


def test_what_a_tick_runs_on():
    scene = plane_scene(np.random.default_rng(5), n_points=8)
    p, p_star = scene.p_C, scene.p_D
    rows, _, _ = features_for_tick(p[:4], p_star[:4], np.ones(4))
    assert list(rows) == [0, 1, 2, 3]
    assert features_for_tick(p[:4], p_star[:4], [1, 1, 0, 1]) == "features_lost"
    assert len(features_for_tick(p, p_star, [1, 1, 0, 1, 1, 1, 0, 1])[0]) == 6
    assert features_for_tick(p, p_star, [1, 1, 1, 0, 0, 0, 0, 0]) == "features_lost"
    line = np.column_stack([np.linspace(100, 400, 8), np.linspace(50, 300, 8)])
    assert features_for_tick(line, line + 1.0, [0, 1, 1, 1, 1, 1, 1, 1]) == "degenerate"


def test_all_yes_and_count_yes_are_yes_flags_all_and_sum():
    rng = np.random.default_rng(2)
    for _ in range(200):
        values = rng.choice([0.0, 1.0, 0.4, 0.6, np.nan, np.inf, -np.inf], size=rng.integers(0, 6))
        for given in (values, values.tolist()):
            assert all_yes(given) == bool(yes_flags(values).all())
            assert count_yes(given) == int(yes_flags(values).sum())
