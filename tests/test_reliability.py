"""Faults and bad input get deliberate, tested behaviour: clear errors, lost features, degenerate
geometry, arm limits, wrong calibration, noise, determinism, and fuzzed input."""

import itertools
import json
import os
import re
import warnings

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator

from tbz_drake import schema
from tbz_drake.app.cli import main
from tbz_drake.builder import build_diagram
from tbz_drake.control import TbzController
from tbz_drake.evaluation import AT_LIMIT, SINGULAR, CalibrationWarning
from tbz_drake.geometry import pose_error
from tbz_drake.kinematics import iiwa_like
from tbz_drake.scenario import Scenario, load_scenario
from tbz_drake.scene import true_image_errors
from tbz_drake.schema import Tagged
from tbz_drake.simulation import simulate
from tbz_drake.vision.camera import intrinsic_matrix
from tbz_drake.vision.homography import estimate_homography

# ---------------------------------------------------------------------------------------------
# 1. Bad scenario input: ValueError from the Python API, exit 2 and one line from the CLI.

BAD_SCENARIOS = [
    ("{teacher: !Showing {}", "YAML syntax error at line 1, column 22"),
    ("{durtion: 3}", "durtion: unknown field; did you mean 'duration'?"),
    ("{controller: !Tbz {gains: {lamda_w: 2.0}}}",
     "controller.gains.lamda_w: unknown field of !Gains; did you mean 'lambda_w'?"),
    ("{duration: twenty}", r"duration: expected a number, got a string \('twenty'\)"),
    ("{camera: !Ideal {seed: 1.5}}", r"camera.seed: expected an integer, got a number \(1.5\)"),
    ("{controller: !Tbz {gains: 3}}", "controller.gains: expected a mapping of fields"),
    ("{controller: tbz}", "controller: the old flat form; write controller: !Tbz {}"),
    ("{A: {l1: -868.0}}", "A: focal terms must be positive"),
    ("{teacher: !Zooming {A_star: {phi: 3.2}}}", r"teacher.A_star: phi must lie in \(0, pi\)"),
    ("{A_hat: {phi: 0.0}}", r"A_hat: phi must lie in \(0, pi\)"),
    ("{target: !Points {markers_T: [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]}}",
     "target.markers_T: needs at least 4 points"),
    ("{target: !Points {markers_T: [[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0, 0.1, 0]]}}",
     "target.markers_T: markers 1, 2 and 3 are collinear"),
    ("{target: !Points {markers_T: [[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0.05], [0, 0.1, 0]]}}",
     "target.markers_T: the markers are not coplanar"),
    ("{duration: 0.0}", "duration: must be a positive finite number"),
    ("{duration: -3}", "duration: must be a positive finite number"),
    ("{duration: .nan}", "duration: must be finite, got nan"),
    ("{X_WT: {xyz: [0.6, .inf, 0]}}", r"X_WT.xyz\[1\]: must be finite, got inf"),
    ("{arm: {q0: [0.2, 0.3, -0.4, -0.9, 0.1, 1.9, .nan]}}", r"arm.q0\[6\]: must be finite"),
    ("[1, 2]", "the top level must be a mapping"),
]
# Refused only when the diagram is built: the scene cannot start.
UNSTARTABLE = [
    ("{teacher: !Zooming {X_WF: {xyz: [0.6, 0.0, -1.2]}}}",
     "teacher.X_WF: the target is behind the fixed camera after its zoom"),
    ("{teacher: !Showing {q_teach: [0, 0, 0, 0, 0, 0, 0]}}",
     "teacher.q_teach: the target is behind the on-board camera at the teach pose"),
    ("{arm: {q0: [0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 3.5]}}",
     r"arm.q0: joint 7 is 3.500 rad, outside its limits"),
    ("{X_WT: {xyz: [0.9, 0.3, 0.0]}}", "arm.q0: marker 1 is outside the 640x480 image"),
]


@pytest.mark.parametrize("text, match", BAD_SCENARIOS)
def test_bad_scenarios_raise_value_error_naming_the_field(text, match):
    with pytest.raises(ValueError, match=match) as raised:
        load_scenario(text=text)
    assert "\n" not in str(raised.value)


@pytest.mark.parametrize("text, match", UNSTARTABLE)
def test_scenarios_that_cannot_start_are_refused_when_built(text, match):
    scenario = load_scenario(text=text)
    with pytest.raises(ValueError, match=match):
        build_diagram(scenario)


@pytest.mark.parametrize("text, match", BAD_SCENARIOS + UNSTARTABLE)
def test_the_cli_exits_2_with_the_same_one_line_message(text, match, tmp_path, capsys):
    with pytest.raises(ValueError) as raised:
        build_diagram(load_scenario(text=text))
    assert main(["run", "--scenario_text", text, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == f"tbz-drake: bad scenario: {raised.value}\n"
    assert re.search(match, err)
    assert not (tmp_path / "results.json").exists()


def test_a_bad_scenario_file_is_named_in_its_error(tmp_path, capsys):
    path = tmp_path / "broken.yaml"
    path.write_text("teacher: !Zooming {}\nduration: [1\n")
    with pytest.raises(ValueError, match=r"broken.yaml: YAML syntax error at line 3"):
        load_scenario(path)
    assert main(["run", str(path), "--out", str(tmp_path)]) == 2
    assert "broken.yaml: YAML syntax error" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# 2. Lost features.

def assert_all_finite(results):
    for key in ("e_w", "e_v", "w_E", "v_E", "q", "qdot", "e_p"):
        assert np.all(np.isfinite(np.asarray(results[key]))), key


def test_a_hidden_marker_stops_the_arm_and_the_loop_resumes_when_it_is_back():
    s = load_scenario(text="{teacher: !Showing {}, duration: 20, camera: !Ideal {faults: "
                           "[{marker: 2, start: 1.5, end: 3.0}]}}")
    results = simulate(scenario=s)
    assert_all_finite(results)
    (lost,) = results["intervals"]["features_lost"]
    assert abs(lost[0] - 1.5) < 0.1 and abs(lost[1] - 3.0) < 0.1
    assert "backing_out" not in results["intervals"]  # hidden inside the image: it waits
    t = np.asarray(results["t"])
    during = (t > lost[0] + 0.05) & (t < lost[1] - 0.05)
    # Zero twist while the marker is hidden, and the arm comes to rest.
    assert np.all(np.asarray(results["w_E"])[during] == 0.0)
    assert np.all(np.asarray(results["v_E"])[during] == 0.0)
    qdot = np.abs(np.asarray(results["qdot"]))
    assert qdot[(t > lost[1] - 0.5) & (t < lost[1] - 0.05)].max() < 2e-3
    assert results["final"]["converged"] and results["final"]["status"] == "ok"
    distance, angle = pose_error(np.asarray(results["final"]["X_WC"]),
                                 np.asarray(results["truth"]["X_WC_teach"]))
    assert distance < 1e-3 and angle < np.radians(0.1)


def test_a_marker_that_leaves_the_view_is_reported_and_nothing_diverges():
    # A desired image rotated by 170 deg: the markers leave the view on the way.
    results = simulate(scenario=load_scenario(
        text="{teacher: !Zooming {X_WF: {rpy_deg: [180, 0, 260]}}, duration: 6}"))
    assert_all_finite(results)
    assert results["final"]["status"] == "features_lost"
    assert not results["final"]["converged"]
    assert "features_lost" in results["final"]["reason"]
    start = results["intervals"]["features_lost"][-1][0]
    t = np.asarray(results["t"])
    assert np.abs(np.asarray(results["qdot"]))[t > start + 1.0].max() < 1e-3


# ---------------------------------------------------------------------------------------------
# 3. Degenerate geometry during a run.

def test_collinear_features_mid_run_are_flagged_and_the_run_continues():
    s = load_scenario(text="{teacher: !Showing {}, duration: 16, camera: !Ideal {faults: "
                           "[{marker: 3, start: 2.0, end: 2.5, kind: !Collinear {}}]}}")
    results = simulate(scenario=s)
    assert_all_finite(results)
    (span,) = results["intervals"]["degenerate"]
    assert abs(span[0] - 2.0) < 0.1 and abs(span[1] - 2.5) < 0.1
    t = np.asarray(results["t"])
    during = (t > span[0] + 0.05) & (t < span[1] - 0.05)
    assert np.all(np.asarray(results["w_E"])[during] == 0.0)
    assert results["final"]["converged"]


@pytest.mark.parametrize("offset", [1e-9, 1e-6])
def test_nearly_collinear_points_are_flagged_not_inverted(offset):
    ctrl = TbzController(A_hat=intrinsic_matrix(868, 878, 345, 245, 1.53), R_EC_hat=np.eye(3),
                         Z1_star_hat=0.6, gains={"lambda_w": 1, "k_n0": 1, "k_n1": .5,
                                                 "k_n2": .5})
    good = np.array([[200.0, 150.0], [450.0, 160.0], [440.0, 380.0], [210.0, 370.0]])
    nearly = np.array([[200.0, 200.0], [300.0, 200.0 + offset], [400.0, 200.0],
                       [250.0, 350.0]])
    w_E, v_E, diag = ctrl.step(nearly, good)
    assert diag.status == "degenerate"
    assert np.all(w_E == 0.0) and np.all(v_E == 0.0)


# ---------------------------------------------------------------------------------------------
# 4. Arm limits and singularities.

EQUILIBRIUM_Q = [0.1243, 0.47, -0.3118, -0.9486, 0.1415, 1.741, 1.4393]


def test_an_unreachable_goal_is_reported_and_the_arm_stays_inside_its_limits():
    # The zoomed view from 1.8 m asks for a camera ~1 m above the target, looking straight
    # down: joint 6 reaches its limit and the arm straightens towards a singularity.
    s = load_scenario(text=f"{{teacher: !Zooming {{X_WF: {{xyz: [0.6, 0.0, 1.8]}}}}, "
                           f"arm: {{q0: {EQUILIBRIUM_Q}}}, duration: 8}}")
    results = simulate(scenario=s)
    assert_all_finite(results)
    reason = results["final"]["reason"]
    assert reason.startswith("goal unreachable") and "joint 6 at its limit" in reason
    plant = iiwa_like().plant
    q, qdot = np.asarray(results["q"]), np.asarray(results["qdot"])
    assert np.all(q >= plant.GetPositionLowerLimits() - 1e-3)
    assert np.all(q <= plant.GetPositionUpperLimits() + 1e-3)
    assert np.all(np.abs(qdot) <= plant.GetVelocityUpperLimits() * 1.05)
    # The arm settles into the nearest pose it can reach (where a feature leaves the view it
    # backs out and stops at last): its speed falls from one half second to the next, or it
    # is at rest (no oscillation), and it is at rest at the end.
    t = np.asarray(results["t"])
    windows = [np.abs(qdot[(t > a) & (t <= a + 0.5)]).max()
               for a in np.arange(t[-1] - 3.0, t[-1] - 1e-9, 0.5)]
    assert all(b < a or b < 1e-9 for a, b in itertools.pairwise(windows)), windows
    assert windows[-1] < 1e-3, windows


def test_a_start_next_to_the_wrist_singularity_is_damped_and_converges():
    from pydrake.multibody.tree import JacobianWrtVariable

    q0 = [0.0, 0.575, 0.0, -2.0, 0.0, 0.02, 0.0]
    plant = iiwa_like().plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    frame = plant.GetFrameByName("iiwa_link_ee")
    J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame,
                                          np.zeros(3), plant.world_frame(), frame)
    # Joint 6 near zero lines up the axes of joints 5 and 7: the wrist's own angular Jacobian
    # (rows w, joints 5-7) is nearly rank 2. The 7-DOF arm as a whole keeps rank 6.
    wrist = np.linalg.svd(J[:3, 4:], compute_uv=False)
    assert wrist[-1] < 0.03 and np.linalg.svd(J, compute_uv=False)[-1] > SINGULAR
    s = load_scenario(text=f"{{teacher: !Showing {{q_teach: [0.0, 0.6, 0.0, -1.95, 0.0, 0.15, "
                           f"0.05]}}, arm: {{q0: {q0}}}, duration: 15}}")
    results = simulate(scenario=s)
    assert_all_finite(results)
    qdot = np.abs(np.asarray(results["qdot"]))
    assert np.all(qdot <= plant.GetVelocityUpperLimits() * 1.05)
    assert results["final"]["converged"], results["final"]["reason"]


# ---------------------------------------------------------------------------------------------
# 5. Wrong calibration.

BAD_CALIBRATION = "{X_EC_hat: {rpy_deg: [0, 0, 100]}, duration: 4}"


def test_beta0_at_or_below_zero_warns_before_the_run_and_the_outcome_is_reported():
    with pytest.warns(CalibrationWarning, match=r"beta0 = -0.218 <= 0"):
        results = simulate(scenario=load_scenario(text=BAD_CALIBRATION))
    assert results["truth"]["beta0"] < 0
    final = results["final"]
    ends = np.linalg.norm(final["e_w"]) < 1e-4 and np.linalg.norm(final["e_v"]) < 1e-4
    assert final["converged"] == (ends and final["status"] == "ok")
    assert final["reason"] != "converged" or final["converged"]
    assert_all_finite(results)


def test_the_cli_prints_the_calibration_warning_in_one_line(tmp_path, capsys):
    main(["run", "--scenario_text", BAD_CALIBRATION, "--out", str(tmp_path), "--no-replay",
          "--no-figures"])
    err = [line for line in capsys.readouterr().err.splitlines()
           if not line.strip().startswith("simulated")]  # the progress lines
    assert len(err) == 1 and err[0].startswith("tbz-drake: warning: beta0 = -0.218 <= 0")


def test_good_calibration_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibrationWarning)
        simulate(scenario=load_scenario(text="{duration: 1.5}"))


# ---------------------------------------------------------------------------------------------
# 6. Noise.

def steady_error(text):
    """RMS over the last 5 s of the noise-free image error of the run of ``text``."""
    s = load_scenario(text=text)
    results = simulate(scenario=s)
    assert_all_finite(results)
    assert results["final"]["status"] == "ok"
    t = np.asarray(results["t"])
    errors = true_image_errors(s, np.asarray(results["q"])[t >= t[-1] - 5.0])
    return float(np.sqrt((errors ** 2).mean())), s


# The paper's controller settles to about 8 sigma at lambda_w = 1, the default (precision stage)
# to 1-2 sigma (benchmarks/noise.py; README).
@pytest.mark.parametrize("sigma", [0.1, 0.5, 1.0])
@pytest.mark.parametrize("refine, bound", [("NoRefine", 10.0), ("ImageRefine", 3.0)])
def test_with_pixel_noise_the_image_error_settles_within_a_multiple_of_sigma(sigma, refine,
                                                                              bound):
    rms, s = steady_error(f"{{teacher: !Showing {{}}, camera: !Ideal {{noise_px: {sigma}, "
                          f"seed: 4}}, duration: 15, controller: !Tbz {{refine: !{refine} {{}}}}}}")
    assert rms < bound * sigma, rms
    start = true_image_errors(s, [s.arm.q0])
    assert rms < 0.2 * np.sqrt((start ** 2).mean())  # it did converge, to a noise band


# Over seeds 3-8 at 0.5 px the default ends at 0.99x (TBS) and 0.95x (TBZ) its teach floor, the
# ratio of the means (benchmarks/noise_seeds.py; docs/reliability.md). Seed 5 is its worst
# against IBVS in TBS.
@pytest.mark.parametrize("teacher", ["Showing", "Zooming"])
@pytest.mark.parametrize("seed", [4, 5])
def test_under_noise_the_default_controller_lands_near_its_teach_floor(teacher, seed):
    s = load_scenario(text=f"{{teacher: !{teacher} {{}}, camera: !Ideal {{noise_px: 0.5, "
                           f"seed: {seed}}}, duration: 15}}")
    results = simulate(scenario=s)
    assert results["final"]["status"] == "ok"
    t = np.asarray(results["t"])
    errors = true_image_errors(s, np.asarray(results["q"])[t >= t[-1] - 5.0])
    steady = float(np.sqrt((errors ** 2).mean()))
    floor = results["truth"]["teach_floor_px"]
    assert 0.1 < floor < 1.5  # a 4-point image at 0.5 px
    assert steady < 1.3 * floor, (steady, floor)


# ---------------------------------------------------------------------------------------------
# 7. Determinism.

def without_command(path):
    """A results.json's text with ``provenance.command`` taken out (what differs between two
    invocations of the same run)."""
    results = json.loads(path.read_text())
    results["provenance"].pop("command")
    return json.dumps(results)


def test_the_same_scenario_and_seed_give_identical_results_json(tmp_path):
    text = "{teacher: !Showing {}, camera: !Ideal {noise_px: 0.5, seed: 7}, duration: 3}"
    paths, codes = [], []
    for name in ("a", "b", "c"):
        seed_text = text if name != "c" else text.replace("seed: 7", "seed: 8")
        codes.append(main(["run", "--scenario_text", seed_text, "--out", str(tmp_path / name),
                           "--no-replay", "--no-figures"]))
        paths.append(tmp_path / name / "results.json")
    assert codes[0] == codes[1] and set(codes) <= {0, 1}
    a, b, c = (without_command(p) for p in paths)
    assert a == b  # to the byte, but the command line that ran it (its --out differs)
    assert a != c
    assert "wall_time_s" not in json.loads(a)
    assert json.loads((tmp_path / "a" / "timing.json").read_text())["wall_time_s"] > 0


# ---------------------------------------------------------------------------------------------
# 8. Fuzzing (FUZZ=1500 in the environment runs many more examples).

FIELDS = list(Scenario.__dataclass_fields__)
scalars = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10),
                    st.booleans(), st.text(max_size=6), st.none())
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=8), st.dictionaries(st.sampled_from(
        ["l1", "l2", "u0", "v0", "phi", "xyz", "rpy_deg", "lambda_w", "k_n0", "marker",
         "start", "end", "kind", "bogus"]), inner, max_size=4)), max_leaves=12)
documents = st.dictionaries(st.one_of(st.sampled_from(FIELDS), st.text(max_size=8)), values,
                            max_size=4)


@settings(max_examples=int(os.environ.get("FUZZ", 60)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(documents)
def test_fuzzed_scenario_files_either_run_or_get_a_value_error(document):
    fuzzed_text_runs_or_gets_a_value_error(yaml.safe_dump(document))


def fuzzed_text_runs_or_gets_a_value_error(text):
    try:
        scenario = load_scenario(text=text)
    except ValueError as error:
        assert "\n" not in str(error).strip()
        return
    scenario.duration = min(scenario.duration, 0.1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CalibrationWarning)  # tested on its own above
            results = simulate(scenario=scenario)
    except ValueError as error:
        assert "\n" not in str(error).strip()
        return
    assert_all_finite(results)


near = st.floats(-0.3, 0.3)
faults = st.lists(st.fixed_dictionaries({
    "marker": st.integers(-1, 5), "start": st.floats(-0.1, 0.2), "end": st.floats(-0.1, 0.3),
    "kind": st.sampled_from([Tagged("Hidden", {}), Tagged("Collinear", {}), "hidden", "x"])}),
    max_size=2)
plausible = st.fixed_dictionaries({}, optional={
    "teacher": st.one_of(
        st.fixed_dictionaries({}, optional={"zoom_end": st.floats(-0.1, 0.2)}).map(
            lambda d: Tagged("Zooming", d)),
        st.just(Tagged("Showing", {}))),
    "duration": st.floats(-0.5, 0.2),
    "camera": st.fixed_dictionaries({}, optional={
        "noise_px": st.floats(-0.5, 3.0), "quantize": st.booleans(),
        "seed": st.integers(-3, 2**40), "faults": faults}).map(lambda d: Tagged("Ideal", d)),
    "Z1_star_hat": st.floats(-0.5, 2.0),
    "camera_rate_hz": st.floats(0.0, 200.0),
    "arm": st.fixed_dictionaries({}, optional={
        "time_step": st.floats(0.0, 0.05),
        "q0": st.lists(near, min_size=7, max_size=7).map(
            lambda d: [a + b for a, b in zip([0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 1.654],
                                             d, strict=False)])}),
    "A_hat": st.fixed_dictionaries({"l1": st.floats(-100.0, 3000.0),
                                    "phi": st.floats(-0.5, 3.5)}),
    "X_EC_hat": st.fixed_dictionaries({"rpy_deg": st.lists(st.floats(-180, 180), min_size=3,
                                                           max_size=3)}),
    "X_WT": st.fixed_dictionaries({"xyz": st.tuples(st.floats(0.3, 0.9), near,
                                                    st.floats(-0.2, 0.4)).map(list)}),
    "controller": st.one_of(
        st.fixed_dictionaries({"gains": st.fixed_dictionaries({"lambda_w": st.floats(-1.0, 5.0),
                                                               "k_n0": st.floats(-1.0, 5.0)})})
        .map(lambda d: Tagged("Tbz", d)),
        st.fixed_dictionaries({"gain": st.floats(-1.0, 5.0)}).map(lambda d: Tagged("Ibvs", d))),
})


@settings(max_examples=int(os.environ.get("FUZZ", 40)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(plausible)
def test_fuzzed_plausible_scenarios_run_or_get_a_value_error(document):
    fuzzed_text_runs_or_gets_a_value_error(schema.flow(document))


@settings(max_examples=int(os.environ.get("FUZZ", 150)), deadline=None)
@given(st.lists(st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)), min_size=0,
                max_size=8),
       st.lists(st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)), min_size=0,
                max_size=8))
def test_fuzzed_point_sets_give_a_finite_twist_or_a_value_error(points, desired):
    ctrl = TbzController(A_hat=intrinsic_matrix(868, 878, 345, 245, 1.53), R_EC_hat=np.eye(3),
                         Z1_star_hat=0.6, gains={"lambda_w": 1, "k_n0": 1, "k_n1": .5,
                                                 "k_n2": .5})
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    p_star = np.asarray(desired, dtype=float).reshape(-1, 2)
    try:
        w_E, v_E, diag = ctrl.step(p, p_star)
    except ValueError as error:
        assert "\n" not in str(error).strip()
        return
    assert np.all(np.isfinite(w_E)) and np.all(np.isfinite(v_E))
    assert diag.status in ("ok", "degenerate")
    try:
        H = estimate_homography(p, p_star)
    except ValueError:
        return
    assert np.all(np.isfinite(H))


# ---------------------------------------------------------------------------------------------
# 9. The noise-aware verdict and the teach floor.

def test_noisy_runs_that_settle_read_converged_and_report_their_teach_floor():
    s = load_scenario(text="{camera: !Ideal {noise_px: 2.0}, duration: 20}")
    results = simulate(scenario=s)
    final, truth = results["final"], results["truth"]
    assert final["converged"], final["verdict"]
    assert "noise explains" in final["verdict"]
    # The best pose for the recorded image is what a perfect controller would reach.
    assert truth["teach_floor_px"] > truth["realizability_residual_px"]
    assert 0.5 * truth["teach_floor_predicted_px"] < truth["teach_floor_px"] < 3.0 * \
        truth["teach_floor_predicted_px"]
    assert np.asarray(truth["teach_spread_px"]).shape == (4, 2)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_at_2_px_the_default_run_reads_converged_at_other_seeds(seed):
    s = load_scenario(text=f"{{camera: !Ideal {{noise_px: 2.0, seed: {seed}}}, duration: 20}}")
    final = simulate(scenario=s)["final"]
    assert final["converged"] and "noise explains" in final["verdict"], final["verdict"]


def test_at_2_px_the_damped_image_law_keeps_joint_6_off_its_limit():
    """Teach by showing, 2 px, seed 5: the recorded image's best fit needs joint 6 past its
    limit, along the plate's tilt, which the image barely shows. Undamped
    (``noise_damping: 0``), the image law led joint 6 into its limit and the run ended tens of
    pixels off; damped by the noise, it settles where its noise explains the image, below the
    teach floor (benchmarks/noise_seeds.py; docs/design.md section 19)."""
    plant = iiwa_like().plant
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    out = {}
    for damping in (0.0, 200.0):
        s = load_scenario(text="{teacher: !Showing {}, camera: !Ideal {noise_px: 2.0, seed: 5}, "
                               "duration: 25, controller: !Tbz {refine: !ImageRefine "
                               f"{{noise_damping: {damping}}}}}}}")
        results = simulate(scenario=s)
        t, q = np.asarray(results["t"]), np.asarray(results["q"])
        errors = true_image_errors(s, q[t >= t[-1] - 5.0])
        margin = float(np.min(np.minimum(q[-1] - lower, upper - q[-1])))
        out[damping] = (float(np.sqrt((errors ** 2).mean())), margin, results["final"],
                        results["truth"]["teach_floor_px"])
    steady, margin, final, floor = out[200.0]
    assert final["converged"] and margin > 0.05, final["verdict"]
    assert steady < floor
    steady, margin, final, floor = out[0.0]
    assert not final["converged"] and margin < AT_LIMIT and steady > 10.0 * floor


@pytest.mark.slow
def test_a_five_minute_hold_at_2_px_keeps_clear_of_the_joint_limits_and_does_not_drift():
    """Teach by showing, 2 px, seed 5, held for 300 s. With the damping alone
    (``noise_deadband: 0``) the law followed the desired image's noise along the plate's tilt
    for minutes and joint 6 ended 0.020 rad from its limit, not converged; the deadband stops
    it where the image's error along the tilt is within the noise: over the last 200 s every
    joint stays 0.1 rad clear, and the noise-free image error of the last minute is at most
    1.1x its value over 20-25 s (benchmarks/long_holds.py; docs/design.md section 19)."""
    s = load_scenario(text="{teacher: !Showing {}, camera: !Ideal {noise_px: 2.0, seed: 5}, "
                           "duration: 300}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        results = simulate(scenario=s)
    t, q = np.asarray(results["t"]), np.asarray(results["q"])
    kinematics = s.arm.kinematics()
    window = q[t >= t[-1] - 200.0]
    room = np.minimum(window - kinematics.lower, kinematics.upper - window).min()
    assert room > 0.1, room

    def rms(mask):
        return float(np.sqrt((true_image_errors(s, q[mask]) ** 2).mean()))

    early, late = rms((t >= 20.0) & (t <= 25.0)), rms(t >= t[-1] - 60.0)
    assert late <= 1.1 * early, (early, late)
    assert results["final"]["converged"], results["final"]["verdict"]


@pytest.mark.slow
def test_a_hold_with_many_teach_frames_averages_the_current_images_noise_down_to_the_floor():
    """Teach by zooming, 30 teach frames at 0.5 px, seed 3 (one of the six of
    docs/design.md section 10.7's table), 25 s: with the hold's falling gain and the current
    image's damping the noise-free image error of the last 5 s is within 1.10x the teach floor;
    with ``hold_average_s: 0`` (a constant gain near the goal, as before) it is 1.65x, the
    loop following each frame's noise along the plate's tilt into the strong directions."""
    def steady(controller):
        s = load_scenario(text="{teacher: !Zooming {teach_frames: 30}, "
                               "camera: !Ideal {noise_px: 0.5, seed: 3}, duration: 25, "
                               f"controller: !Tbz {{refine: !ImageRefine {{{controller}}}}}}}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            results = simulate(scenario=s)
        t, q = np.asarray(results["t"]), np.asarray(results["q"])
        error = float(np.sqrt((true_image_errors(s, q[t >= t[-1] - 5.0]) ** 2).mean()))
        assert results["final"]["converged"], results["final"]["verdict"]
        return error / results["truth"]["teach_floor_px"]

    held, constant = steady(""), steady("hold_average_s: 0")
    assert held <= 1.10 and constant >= 1.3, (held, constant)


def knocked_hold(refine):
    """Teach by showing at 1 px (seed 5), the image law holding: 20 s in, joint 1's commanded
    position is knocked by 3 mrad (the target's image moves by about 1 px RMS, under
    ``hold_reset_px``); the noise-free image error's RMS over 19-20 s and over 22-23 s [px]."""
    s = load_scenario(text="{teacher: !Showing {}, camera: !Ideal {noise_px: 1.0, seed: 5}, "
                           "duration: 23, controller: !Tbz {refine: !ImageRefine {"
                           f"{refine}}}}}}}")
    built = build_diagram(s)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    simulator.AdvanceTo(20.0)
    integral = built.diagram.GetSubsystemByName("joint_velocity_integrator") \
        .GetSubsystemByName("integral")
    integral_context = integral.GetMyMutableContextFromRoot(context)
    q_d = integral_context.get_discrete_state_vector().CopyToVector()
    q_d[1] += 0.003
    integral_context.SetDiscreteState(q_d)
    simulator.AdvanceTo(23.0)
    t, series = built.logs(context)
    q = series["state"][:, :s.arm.kinematics().num_positions]
    errors = true_image_errors(s, q)

    def rms(start, end):
        return float(np.sqrt((errors[(t >= start) & (t < end)] ** 2).mean()))

    return rms(19.0, 20.0), rms(22.0, 23.0)


def test_a_noisy_hold_takes_a_small_knock_out_in_seconds():
    """The hold's falling gain averages the noise, and a knock under ``hold_reset_px`` would
    wait on it: with ``hold_rise_px: 0`` the error 2-3 s after the knock is still 0.3 px above
    where it was. The rise detector starts the hold again at the full gain, and the error is
    back within 0.1 px (docs/design.md section 10.7)."""
    before, after = knocked_hold("")
    assert after < before + 0.1, (before, after)
    before_off, after_off = knocked_hold("hold_rise_px: 0.0")
    assert before_off == before and after_off > before + 0.3, (before_off, after_off)


def test_the_noisy_verdict_reads_a_joint_at_its_limit_or_a_loop_still_moving_as_not_converged():
    from tbz_drake.evaluation import verdict

    s = load_scenario(text="{camera: !Ideal {noise_px: 1.0}}")
    plant = iiwa_like().plant
    limits = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    t = np.arange(0.0, 3.0, 1.0 / 30.0)
    n = len(t)
    rng = np.random.default_rng(0)
    p_star = np.tile([100.0, 100.0, 200.0, 100.0, 200.0, 200.0, 100.0, 200.0], (n, 1))
    q = np.tile([0.2, 0.3, -0.3, -0.9, 0.1, 1.9, 1.6], (n, 1))
    series = {"status": np.zeros((n, 1)), "stage": np.ones((n, 1)),
              "pixels": p_star + rng.normal(scale=1.0, size=p_star.shape), "p_star": p_star,
              "w_E": rng.normal(scale=0.01, size=(n, 3)),
              "v_E": rng.normal(scale=0.01, size=(n, 3)),
              "state": np.hstack([q, np.zeros_like(q)])}
    truths = {"teach_fit_px": 0.5}
    assert verdict(s, t, series, truths, limits)[0]  # settled within its noise band
    moving = dict(series, pixels=series["pixels"] + 10.0)
    assert not verdict(s, t, moving, truths, limits)[0]  # far from its image: still moving
    drifting = dict(series, w_E=series["w_E"] + 0.2)
    assert not verdict(s, t, drifting, truths, limits)[0]
    at_limit = dict(series, state=np.hstack([q + np.array([0, 0, 0, 0, 0, 0.19, 0]),
                                             np.zeros_like(q)]))
    converged, detail = verdict(s, t, at_limit, truths, limits)
    assert not converged and detail == "joint 6 at its limit"


def test_teach_frames_are_checked():
    with pytest.raises(ValueError, match=r"teacher\.teach_frames: must be an integer from 1"):
        load_scenario(text="{teacher: !Showing {teach_frames: 0}}")
