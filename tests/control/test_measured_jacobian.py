"""The image Jacobian measured from the flange's motion (tbz_drake.control.measured_jacobian)."""

import numpy as np
import pytest

from tbz_drake.control.measured_jacobian import (
    JacobianFit,
    MeasuredJacobianParams,
    flange_displacement,
    flange_to_camera,
)
from tbz_drake.geometry import rotation_from_axis_angle


def moved(X, delta):
    """``X`` moved by the body displacement ``delta = [w; v]`` (exact for the rotation)."""
    out = X.copy()
    angle = np.linalg.norm(delta[:3])
    if angle > 0:
        out[:3, :3] = X[:3, :3] @ rotation_from_axis_angle(delta[:3] / angle, angle)
    out[:3, 3] = X[:3, 3] + X[:3, :3] @ delta[3:]
    return out


def start_pose():
    X = np.eye(4)
    X[:3, :3] = rotation_from_axis_angle(np.array([1.0, 2.0, -0.5]) / np.sqrt(5.25), 0.7)
    X[:3, 3] = [0.4, -0.1, 0.6]
    return X


def test_the_displacement_is_the_body_twist_of_the_move():
    X = start_pose()
    delta = np.array([0.01, -0.02, 0.005, 0.003, 0.001, -0.004])
    assert np.allclose(flange_displacement(X, moved(X, delta)), delta, atol=1e-12)
    assert np.allclose(flange_displacement(X, X), 0.0)


def test_flange_to_camera_inverts_the_mapping_of_eq_31():
    R_EC = rotation_from_axis_angle(np.array([0.0, 0.6, 0.8]), 0.4)
    p_EC = np.array([0.06, -0.01, 0.02])
    w_C, v_C = np.array([0.1, -0.2, 0.3]), np.array([0.02, 0.01, -0.03])
    w_E = R_EC @ w_C
    v_E = R_EC @ v_C - np.cross(w_E, p_EC)
    assert np.allclose(flange_to_camera(R_EC, p_EC) @ np.r_[w_E, v_E], np.r_[v_C, w_C])


class LinearCamera:
    """Pixels that move exactly by ``J`` times the flange's displacement."""

    def __init__(self, J, seed=0, noise_px=0.0):
        self.J, self.X, self.p0 = J, start_pose(), np.linspace(100.0, 500.0, J.shape[0])
        self.x = np.zeros(6)
        self.rng, self.noise_px = np.random.default_rng(seed), noise_px

    def move(self, delta):
        self.X, self.x = moved(self.X, delta), self.x + delta

    def pixels(self):
        return self.p0 + self.J @ self.x + self.rng.normal(0.0, self.noise_px, len(self.p0)) \
            if self.noise_px else self.p0 + self.J @ self.x


def true_and_model(seed=1):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(8, 6)) * [3000, 3000, 300, 200, 10, 10]
    return J, J * (1.0 + 0.2 * rng.normal(size=J.shape))


def setup():
    """``(J, J_model, fit, camera)``: a true Jacobian, a model 20% off, an empty fit and a
    linear camera."""
    J, J_model = true_and_model()
    return J, J_model, JacobianFit(4), LinearCamera(J)


def run_probe(fit, camera, J_model, period=1.0 / 30.0):
    memory = fit.update(fit.initial_memory(), camera.pixels(), camera.X.ravel())
    memory = fit.start_probe(memory, J_model)
    frames = 0
    while (twist := fit.probe_twist(memory, period)) is not None:
        camera.move(twist * period)
        memory = fit.update(memory, camera.pixels(), camera.X.ravel())
        frames += 1
    return memory, frames


def test_the_probe_measures_the_jacobian_and_returns_to_its_start():
    J, J_model, fit, camera = setup()
    memory, frames = run_probe(fit, camera, J_model)
    assert frames == fit.probe_length == 24
    assert np.allclose(camera.x, 0.0, atol=1e-15)  # each probe ends where it began
    assert fit.measured(memory)
    measured = fit.jacobian(memory, J_model)
    # The model is 20% off; the measurement is exact but for the prior's weight.
    assert np.linalg.norm(J_model - J) / np.linalg.norm(J) > 0.1
    assert np.linalg.norm(measured - J) / np.linalg.norm(J) < 1e-3
    # Every direction was excited, the weakest ones too.
    S_dd, _ = fit.samples(memory)
    assert np.linalg.eigvalsh(S_dd).min() > 0.0


def test_each_probe_moves_the_image_by_probe_px_or_the_flange_by_its_bounds():
    _J, J_model = true_and_model()
    params = MeasuredJacobianParams()
    fit = JacobianFit(4, params)
    memory = fit.start_probe(fit.initial_memory(), J_model)
    legs = memory[fit._at["B"]].reshape(6, 6) * params.probe_frames
    image = np.linalg.norm(J_model @ legs, axis=0) / np.sqrt(4)
    turn, shift = np.linalg.norm(legs[:3], axis=0), np.linalg.norm(legs[3:], axis=0)
    assert np.all(turn <= params.probe_rad * (1 + 1e-12))
    assert np.all(shift <= params.probe_m * (1 + 1e-12))
    at_bound = np.isclose(turn, params.probe_rad) | np.isclose(shift, params.probe_m)
    assert np.all(np.isclose(image, params.probe_px) | at_bound)
    assert np.isclose(image, params.probe_px).sum() >= 2


def test_the_noise_estimate_reads_white_noise_and_not_smooth_motion():
    J, _J_model = true_and_model()
    fit = JacobianFit(4)
    for sigma, low, high in ((0.5, 0.4, 0.6), (0.0, 0.0, 1e-4)):
        camera = LinearCamera(J, seed=3, noise_px=sigma)
        memory = fit.initial_memory()
        for k in range(300):
            # A smooth, decaying motion, as a settling loop makes.
            camera.move(np.full(6, 1e-4) * np.exp(-k / 30.0))
            memory = fit.update(memory, camera.pixels(), camera.X.ravel())
        assert low <= fit.noise_px(memory) <= high
        # Under noise the stage neither probes nor leaves the model.
        assert fit.may_probe(memory) == (sigma == 0.0)


def test_a_pixelised_camera_keeps_the_model():
    """Features rounded to a 0.05 px grid (a rendered camera's pixelisation is a few hundredths
    of a pixel): the probe's motions are as small, the fit misses, the model stays."""
    J, J_model, fit, camera = setup()
    exact, _ = run_probe(fit, camera, J_model)
    assert fit.fit_residual(exact) < 1e-6

    class Pixelised(LinearCamera):
        def pixels(self):
            return np.round(super().pixels() / 0.05) * 0.05

    rounded, _ = run_probe(fit, Pixelised(J), J_model)
    assert fit.fit_residual(rounded) > fit.params.residual
    assert not fit.measured(rounded)
    assert fit.jacobian(rounded, J_model) is J_model


def test_under_noise_the_jacobian_is_the_model():
    """A probe's motions are hundredths of a pixel: under 0.5 px of noise its fit misses by
    far more than ``residual``, and the model stays."""
    J, J_model, fit, _ = setup()
    memory, _ = run_probe(fit, LinearCamera(J, seed=5, noise_px=0.5), J_model)
    assert fit.fit_residual(memory) > 2 * fit.params.residual
    assert not fit.measured(memory)
    assert fit.jacobian(memory, J_model) is J_model


def test_a_hidden_feature_drops_the_held_frame():
    _J, _J_model, fit, camera = setup()
    memory = fit.update(fit.initial_memory(), camera.pixels(), camera.X.ravel())
    assert memory[0] == 1.0
    assert fit.update(memory, None, None)[0] == 0.0
    assert fit.update(memory, np.full(8, np.nan), camera.X.ravel())[0] == 0.0


@pytest.mark.parametrize("field,value", [("probe_px", 0.0), ("probe_rad", -1.0),
                                         ("prior_px", float("nan")), ("probes", 0),
                                         ("probe_frames", 1.5)])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"jacobian.{field}"):
        MeasuredJacobianParams(**{field: value}).check()


def test_the_white_noise_estimate_is_not_raised_by_a_fast_turn():
    """A fast, changing motion reads as noise in the second differences (the probe's gate),
    not in the white-noise estimate of the image law's damping; with noise and a still image
    both read it."""
    J, _ = true_and_model()
    fit = JacobianFit(4)
    for sigma, moving in ((0.0, True), (1.0, False), (1.0, True)):
        camera = LinearCamera(J, seed=4, noise_px=sigma)
        memory = fit.initial_memory()
        for k in range(150):
            if moving:  # the image swings by tens of pixels a second, back and forth
                camera.move(np.array([5e-3, -2.5e-3, 7.5e-3, 0.0, 0.0, 0.0]) * np.sin(k / 5.0))
            memory = fit.update(memory, camera.pixels(), camera.X.ravel())
        white = np.sqrt(fit.white_noise_var(memory))
        if sigma == 0.0:
            assert fit.noise_px(memory) > 1.0 and white < 0.05
        elif not moving:
            assert 0.8 <= white <= 1.2 and 0.8 <= fit.noise_px(memory) <= 1.2
        else:
            assert white <= 1.2
