"""The adaptive depth estimate (``depth: !AdaptiveDepth``, the paper's Remark 2): the update
law's sign, its projection and its Lyapunov function, on its own and along a kinematic run (the
closed loop is tests/controllers/test_tbz_controller.py)."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tbz_drake.control.depth import (
    DepthParams,
    camera_twist_from_poses,
    caution_factor,
    depth_lyapunov,
    depth_measurement,
    depth_update,
    direct_law_rate,
    initial_estimate,
)
from tbz_drake.geometry import inverse, look_at, pose, rotation_from_vector

PARAMS = DepthParams()


def test_the_update_moves_the_estimate_towards_the_measured_depth():
    phi = np.array([0.02, -0.01, 0.05])
    for guess, truth in ((0.3, 0.6), (1.2, 0.6)):
        est = initial_estimate(guess, PARAMS)
        new = depth_update(est, phi / truth, phi, PARAMS)  # y = theta phi, theta = 1/Z1*
        assert (new.z1_star_hat - est.z1_star_hat) * (truth - guess) > 0
        assert abs(new.z1_star_hat - truth) < abs(est.z1_star_hat - truth)
        assert new.P < est.P


def test_no_motion_leaves_the_estimate_and_bad_measurements_are_skipped():
    est = initial_estimate(0.6, PARAMS)
    assert depth_update(est, np.ones(3), np.zeros(3), PARAMS) == est
    assert depth_update(est, np.full(3, np.nan), np.ones(3), PARAMS) == est
    assert depth_update(est, np.ones(3), np.array([np.inf, 0.0, 0.0]), PARAMS) == est


def test_the_projection_keeps_the_estimate_in_its_band():
    est = initial_estimate(0.6, PARAMS)
    phi = np.array([0.0, 0.0, 0.1])
    near = depth_update(est, phi / 0.01, phi, PARAMS)   # a measured depth of 1 cm
    far = depth_update(est, phi / 100.0, phi, PARAMS)   # and of 100 m
    assert near.z1_star_hat == pytest.approx(0.6 / PARAMS.band)
    assert far.z1_star_hat == pytest.approx(0.6 * PARAMS.band)
    wrong_sign = depth_update(est, -phi / 0.6, phi, PARAMS)
    assert wrong_sign.theta > 0.0


@settings(max_examples=60, deadline=None)
@given(guess=st.floats(0.2, 2.0), truth=st.floats(0.2, 2.0), seed=st.integers(0, 10_000))
def test_the_lyapunov_function_never_increases_on_exact_measurements(guess, truth, seed):
    rng = np.random.default_rng(seed)
    params = DepthParams(band=20.0)
    est = initial_estimate(guess, params)
    V = depth_lyapunov(est, 1.0 / truth)
    for _ in range(20):
        phi = rng.normal(scale=rng.uniform(0.0, 0.1), size=3)
        est = depth_update(est, phi / truth, phi, params)
        V_next = depth_lyapunov(est, 1.0 / truth)
        assert V_next <= V * (1.0 + 1e-9) + 1e-12
        V = V_next


def test_the_caution_starts_low_and_ends_at_one():
    est = initial_estimate(0.6, PARAMS)
    assert caution_factor(est, PARAMS) == pytest.approx(1.0 / (1.0 + (PARAMS.band - 1.0) ** 2))
    informed = est._replace(P=1e-8)
    assert caution_factor(informed, PARAMS) == pytest.approx(1.0, abs=1e-6)
    assert caution_factor(est, DepthParams(caution=0.0)) == 1.0


def test_the_direct_law_can_only_raise_the_estimate():
    rng = np.random.default_rng(1)
    gains = {"k_n1": 1.0, "k_n2": 0.5}
    rates = [direct_law_rate(rng.normal(size=3), rng.normal(scale=0.3, size=2), gains)
             for _ in range(200)]
    assert min(rates) >= 0.0 and max(rates) > 0.0


def kinematic_measurements(truth_Z1_star, dt=1.0 / 30.0, steps=60, seed=0):
    """Exact geometry: a camera moving on a random smooth path towards a desired pose looking
    at point 1, giving the frames' ``(m1, alpha_1)`` and the poses of E (camera offset in E)."""
    rng = np.random.default_rng(seed)
    p_W1 = np.array([0.02, -0.01, 0.0])
    X_WC_star = look_at(np.array([0.0, 0.0, truth_Z1_star]), np.zeros(3))
    X_EC = pose(rotation_from_vector([0.0, 0.1, 0.0]), [0.06, 0.0, 0.02])
    w, v = rng.normal(scale=0.3, size=3), rng.normal(scale=0.05, size=3)
    X_WC = X_WC_star @ pose(rotation_from_vector(0.3 * rng.normal(size=3)),
                            rng.normal(scale=0.05, size=3))
    frames = []
    for _ in range(steps):
        p_C = (inverse(X_WC) @ np.r_[p_W1, 1.0])[:3]
        Z1_star = (inverse(X_WC_star) @ np.r_[p_W1, 1.0])[2]
        frames.append((p_C / p_C[2], Z1_star / p_C[2], X_WC @ inverse(X_EC)))
        X_WC = X_WC @ pose(rotation_from_vector(w * dt), v * dt)
        w, v = 0.9 * w + rng.normal(scale=0.05, size=3), 0.9 * v + rng.normal(scale=0.01, size=3)
    return frames, X_EC


@pytest.mark.parametrize("guess", [0.3, 1.2])
def test_along_a_kinematic_run_the_estimate_converges_and_V_falls(guess):
    truth = 0.6
    frames, X_EC = kinematic_measurements(truth)
    est = initial_estimate(guess, PARAMS)
    V0 = depth_lyapunov(est, 1.0 / truth)
    values = [V0]
    for (m0, a0, X0), (m1, a1, X1) in itertools.pairwise(frames):
        w_C, v_C = camera_twist_from_poses(X0, X1, X_EC, 1.0 / 30.0)
        e0 = np.array([m0[0], m0[1], -np.log(a0)])
        e1 = np.array([m1[0], m1[1], -np.log(a1)])
        est = depth_update(est, *depth_measurement(e0, e1, m0, m1, a0, a1, w_C, v_C, 1.0 / 30.0),
                           PARAMS)
        values.append(depth_lyapunov(est, 1.0 / truth))
    assert est.z1_star_hat == pytest.approx(truth, rel=0.01)
    assert values[-1] < 1e-2 * V0
    # Along the way V may only rise by the discretisation error of one frame's measurement.
    assert all(b <= a + 1e-3 * V0 for a, b in itertools.pairwise(values))
