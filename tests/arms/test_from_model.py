"""``arm: !FromModel``: any arm from its model file, here the 6-joint arm that ships in models/
(diagrams/six_joint_arm.yaml): its limits from the model, its checks, its runs and a sweep."""

import numpy as np
import pytest
from conftest import run_quietly, scenario_of

from tbz_drake.geometry import pose_error
from tbz_drake.kinematics import from_model

SIX = "six_joint_arm.yaml"
URL = "package://tbz_drake_models/six_joint_arm.urdf"


def test_the_limits_come_from_the_model():
    kinematics = from_model(URL, "arm6_base", "arm6_flange")
    assert kinematics.num_positions == 6
    np.testing.assert_allclose(kinematics.upper, [3.14159, 3.14159, 2.79253, 6.28319, 6.28319,
                                                  6.28319])
    np.testing.assert_allclose(kinematics.v_max, [2.0944, 2.0944, 3.14159, 3.14159, 3.14159,
                                                  3.14159])
    # Straight up in the zero configuration: 0.16 + 0.43 + 0.39 + 0.13 + 0.10 + 0.10 m.
    np.testing.assert_allclose(kinematics.flange_pose(np.zeros(6))[:3, 3], [0, 0, 1.31],
                               atol=1e-12)


@pytest.mark.parametrize("text, match", [
    ("{arm: !FromModel {}}", "arm.file: needs a name"),
    ("{arm: !FromModel {file: no/such.urdf, base_frame: b, flange_frame: f, q0: [0]}}",
     "arm.file: no such file: no/such.urdf"),
    (f"{{arm: !FromModel {{file: '{URL}', base_frame: nowhere, flange_frame: arm6_flange, "
     "q0: [0, 0, 0, 0, 0, 0]}}", "arm: the arm model .* has no frame 'nowhere'"),
    (f"{{arm: !FromModel {{file: '{URL}', base_frame: arm6_base, flange_frame: arm6_flange, "
     "q0: [0, 0, 0]}}", "arm.q0: needs 6 joint angles, got 3"),
    (f"{{arm: !FromModel {{file: '{URL}', base_frame: arm6_base, flange_frame: arm6_flange, "
     "q0: [0, 0, 4, 0, 0, 0]}}", r"arm.q0: joint 3 is 4.000 rad, outside its limits"),
    (f"{{arm: !FromModel {{file: '{URL}', base_frame: arm6_base, flange_frame: arm6_flange, "
     "q0: [-0.219, 0.384, 0.756, -1.309, -3.225, -1.678]}, teacher: !Showing {}}",
     "teacher.q_teach: !FromModel has no default teach pose; give one")])
def test_a_bad_model_or_pose_is_named(text, match):
    from tbz_drake.builder import build_diagram

    with pytest.raises(ValueError, match=match):
        build_diagram(scenario_of(text))


def test_teach_by_showing_returns_to_the_teach_pose():
    s = scenario_of("{teacher: !Showing {}, duration: 15}", SIX)
    results = run_quietly(s)
    assert results["final"]["converged"], results["final"]["verdict"]
    distance, angle = pose_error(np.asarray(results["final"]["X_WC"]),
                                 np.asarray(results["truth"]["X_WC_teach"]))
    assert distance < 1e-3 and np.degrees(angle) < 0.1
    assert np.asarray(results["q"]).shape[1] == 6


def test_the_default_teach_by_zooming_run_lands_near_the_best_image():
    results = run_quietly(scenario_of(path=SIX))
    final = results["final"]
    rms = float(np.sqrt(np.mean(np.square(final["pixel_error"]))))
    assert final["converged"], final["verdict"]
    assert rms <= 1.02 * results["truth"]["realizability_residual_px"]


@pytest.mark.slow
def test_a_sweep_on_it_converges_in_every_reachable_trial(tmp_path):
    """Ten trials here (about 20 s); the 50 of docs/sweeps.md all converge too."""
    from tbz_drake.app.sweep.execution import execute
    from tbz_drake.app.sweep.sampling import SweepConfig, make_tasks

    tasks = make_tasks(scenario_of(path=SIX), SweepConfig(runs=10, controllers=("tbz",)))
    rows = execute(tasks, workers=2)
    reachable = [row for row in rows if row["reachable"]]
    assert len(reachable) >= 8
    failed = [(row["trial"], row.get("reason")) for row in reachable if not row.get("converged")]
    assert not failed, failed
