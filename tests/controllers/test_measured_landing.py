"""The measured Jacobian in the closed loop: with a large calibration error, teach by zooming
lands at the best achievable image, where the model's Jacobian stops short of it
(docs/design.md section 18)."""

import pytest
from conftest import scenario_of

from tbz_drake.app.sweep.execution import run_trial
from tbz_drake.app.sweep.sampling import SweepConfig, sample_trial
from tbz_drake.scenario import dump_scenario
from tbz_drake.schema import flow

#: A held-out trial: focal +-30%, principal point +-40 px, camera-to-hand rotation <= 12 deg.
CONFIG = SweepConfig(focal=0.3, principal=40.0, rotation=12.0)
TRIAL = 1


@pytest.fixture(scope="module")
def landings():
    scenario = scenario_of(path="teach_by_zooming.yaml")
    overrides = flow(sample_trial(scenario, CONFIG, TRIAL))
    rows = {}
    for controller in ("tbz", "tbz_model"):
        rows[controller] = run_trial({
            "scenario_yaml": dump_scenario(scenario), "overrides_yaml": overrides,
            "controller": controller, "trial": TRIAL, "duration": 20.0, "timeout_s": 300})
    return rows


def test_the_measured_jacobian_lands_at_the_best_image(landings):
    measured, model = landings["tbz"], landings["tbz_model"]
    assert measured["outcome"] == model["outcome"] == "ok"
    assert measured["converged"] and model["converged"]
    # The model's fixed point is where J_hat^T e = 0: 1.19x the best in this trial.
    assert model["image_ratio"] > 1.1
    assert measured["image_ratio"] < 1.01
    # Both are the same loop until the probe: the same time to 1 px.
    assert measured["time_to_converge_s"] == pytest.approx(model["time_to_converge_s"], abs=0.2)
