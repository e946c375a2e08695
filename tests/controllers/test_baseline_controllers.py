"""IBVS, PBVS and HBVS as scenario controllers: closed loops in the diagram on the same pixels
and calibration as TBZ, and their config types' checks."""

import numpy as np
import pytest
from conftest import run_quietly, scenario_of

from tbz_drake.geometry import pose_error


@pytest.mark.parametrize("controller", ["Ibvs", "Pbvs", "Hbvs"])
def test_baselines_servo_the_arm_to_the_teach_pose(controller):
    s = scenario_of(f"{{teacher: !Showing {{}}, controller: !{controller} {{}}, duration: 15}}")
    results = run_quietly(s)
    assert results["final"]["converged"], results["final"]["reason"]
    distance, angle = pose_error(np.asarray(results["final"]["X_WC"]),
                                 np.asarray(results["truth"]["X_WC_teach"]))
    assert distance < 1e-3 and np.degrees(angle) < 0.1


def test_the_scenario_refuses_unknown_controllers_and_bad_fields():
    with pytest.raises(ValueError, match=r"controller: unknown type !Lqr; choose from !Tbz, "
                                         r"!Ibvs, !Pbvs or !Hbvs"):
        scenario_of("{controller: !Lqr {}}")
    with pytest.raises(ValueError, match=r"controller.interaction: must be !AtMean \{\}, "
                                         r"!AtCurrent \{\} or !AtDesired \{\}, got 'both'"):
        scenario_of("{controller: !Ibvs {interaction: both}}")
    with pytest.raises(ValueError, match=r"controller.interaction: unknown type !Both; choose "
                                         r"from !AtMean, !AtCurrent or !AtDesired"):
        scenario_of("{controller: !Ibvs {interaction: !Both {}}}")
    with pytest.raises(ValueError, match=r"controller.depths: must be !HomographyDepths \{\} or "
                                         r"!LayoutDepths \{\}, got 'true_depths'"):
        scenario_of("{controller: !Ibvs {depths: true_depths}}")
    with pytest.raises(ValueError, match=r"controller.depths: layout: a string choice of an "
                                         r"earlier form; write controller: !Ibvs \{depths: "
                                         r"!LayoutDepths \{\}\}"):
        scenario_of("{controller: !Ibvs {depths: layout}}")
    with pytest.raises(ValueError, match=r"controller\.gain: must be a positive finite number"):
        scenario_of("{controller: !Hbvs {gain: -1}}")
    with pytest.raises(ValueError, match=r"controller.refine: unknown field of !Pbvs"):
        scenario_of("{controller: !Pbvs {refine: !NoRefine {}}}")


def test_a_large_rotation_about_the_optical_axis_defeats_ibvs_but_not_tbz():
    tbz = run_quietly(scenario_of(path="optical_axis_rotation.yaml"))
    assert tbz["final"]["converged"]
    ibvs = run_quietly(scenario_of("{controller: !Ibvs {}, duration: 4}",
                                   "optical_axis_rotation.yaml"))
    assert not ibvs["final"]["converged"]
    assert ibvs["final"]["status"] == "features_lost"


def test_ibvs_with_the_layout_depths_lands_at_the_best_pose_on_a_tilted_target():
    """The precision stage's depths given to IBVS too: the same equilibrium, a fair peer."""
    results = {depths: run_quietly(scenario_of(
        f"{{controller: !Ibvs {{depths: !{depths.capitalize()}Depths {{}}}}}}",
        "tilted_target.yaml")) for depths in ("homography", "layout")}
    best = results["layout"]["truth"]["realizability_residual_px"]
    rms = {k: float(np.sqrt(np.mean(np.square(r["final"]["pixel_error"]))))
           for k, r in results.items()}
    assert results["layout"]["final"]["converged"]
    assert rms["layout"] < 1.02 * best < rms["homography"], rms
