"""The best achievable image and the teach floor: the least-squares pose of a desired image,
and the linearised prediction of how far a noisy desired image's best pose lands from the
exact one, against Monte Carlo."""

import numpy as np
import pytest
from conftest import scenario_of

from tbz_drake.scene import desired_pixels, marker_positions, teach_floor
from tbz_drake.vision.realizability import best_camera_pose, predicted_teach_floor


@pytest.mark.parametrize("teacher", ["Showing", "Zooming"])
def test_the_predicted_teach_floor_matches_monte_carlo(teacher):
    s = scenario_of(f"{{teacher: !{teacher} {{}}}}")
    goal = s.teacher.ground_truth(s)
    exact = desired_pixels(s)
    rng = np.random.default_rng(11)
    sigma, draws = 0.5, 200
    squares = []
    for _ in range(draws):
        floor, _ = teach_floor(s, exact + rng.normal(scale=sigma, size=exact.shape),
                               goal.X_WC_goal)
        squares.append(floor ** 2)
    measured = np.sqrt(np.mean(squares))  # the RMS floor over the draws
    predicted = predicted_teach_floor(goal.residual_px, sigma, len(exact))
    assert measured == pytest.approx(predicted, rel=0.1), (measured, predicted)
    # Averaging K frames divides the noise part by sqrt(K).
    assert predicted_teach_floor(goal.residual_px, sigma, 4, 25) == pytest.approx(
        np.sqrt(goal.residual_px ** 2 + 6 * sigma ** 2 / 100))


def test_the_best_pose_of_an_exact_image_is_the_pose_that_took_it():
    s = scenario_of("{teacher: !Showing {}}")
    goal = s.teacher.ground_truth(s)
    start = goal.X_WC_goal.copy()
    start[:3, 3] += [0.03, -0.02, 0.05]  # well off, so that a full Gauss-Newton step overshoots
    X, rms = best_camera_pose(marker_positions(s), s.A.matrix(), desired_pixels(s), start)
    assert rms < 1e-6 and np.abs(X - goal.X_WC_goal).max() < 1e-6
    floor, _ = teach_floor(s, desired_pixels(s), start)
    assert floor < 1e-6


def test_bad_arguments_of_the_prediction_are_named():
    with pytest.raises(ValueError, match="num_features: needs at least 4"):
        predicted_teach_floor(0.0, 0.5, 3)
    with pytest.raises(ValueError, match="frames: must be at least 1"):
        predicted_teach_floor(0.0, 0.5, 4, 0)
