"""The scenario: typed choices read from YAML, one-line errors that name the field, the old
flat form refused with its new spelling, one deep merge, and names derived from the types."""

import dataclasses
import typing

import pytest
from conftest import DIAGRAMS, scenario_of

from tbz_drake import schema
from tbz_drake.cameras import CAMERA_TYPES, CameraChoice
from tbz_drake.cameras.ideal import Ideal
from tbz_drake.cameras.rendered import Klt, Rendered
from tbz_drake.control.interaction import AtCurrent
from tbz_drake.controllers import CONTROLLER_TYPES, ControllerChoice, controller_variants
from tbz_drake.controllers.base import ControllerConfig
from tbz_drake.controllers.ibvs import Ibvs, LayoutDepths
from tbz_drake.controllers.tbz import AdaptiveDepth, NoRefine, Tbz
from tbz_drake.legacy import upgrade
from tbz_drake.scenario import Scenario, dump_scenario, load_scenario, merge_scenario
from tbz_drake.targets import Grid, Points
from tbz_drake.teachers import Showing, Zooming


def test_each_choice_is_read_from_its_tag():
    s = scenario_of("{teacher: !Showing {q_teach: [0.1, 0.4, -0.3, -1.2, 0.2, 1.6, 1.3]}, "
                    "camera: !Rendered {extractor: !Klt {}, supersample: 2}, "
                    "controller: !Tbz {refine: !NoRefine {}, depth: !AdaptiveDepth {band: 3}},"
                    " target: !Discs {}, arm: !Simulated {time_step: 0.001}}")
    assert isinstance(s.teacher, Showing) and s.teacher.q_teach[0] == 0.1
    assert isinstance(s.camera, Rendered) and isinstance(s.camera.extractor, Klt)
    assert s.camera.supersample == 2
    assert isinstance(s.controller.refine, NoRefine) and s.controller.depth.band == 3.0
    assert s.arm.time_step == 0.001
    assert isinstance(scenario_of("{target: !Grid {}}").target, Grid)
    assert len(scenario_of(path="many_features.yaml").target.markers_T) == 16


@pytest.mark.parametrize("text, match", [
    ("{durtion: 3}", "durtion: unknown field; did you mean 'duration'"),
    ("{teachr: !Showing {}}", "teachr: unknown field; did you mean 'teacher'"),
    ("{teacher: !Showin {}}", r"teacher: unknown type !Showin; choose from !Zooming or "
                              r"!Showing; did you mean !Showing\?"),
    ("{teacher: !Zooming {q_teach: [0, 0, 0, 0, 0, 0, 0]}}",
     r"teacher.q_teach: unknown field of !Zooming"),
    ("{camera: !Ideal {noise_px: -1}}", "camera.noise_px: must be a finite number >= 0"),
    ("{camera: !Ideal {noise_px: lots}}", r"camera.noise_px: expected a number, got a string"),
    ("{camera: !Ideal {faults: [{marker: 9, end: 1}]}}",
     r"camera.faults\[0\].marker: must be from 1 to 4, got 9"),
    ("{camera: !Rendered {supersample: 9}}", "camera.supersample: must be an integer from 1 "
                                             "to 4"),
    ("{camera: !Rendered {extractor: !Klt {}}, target: !Grid {}}",
     r"camera.extractor: !Klt tracks the 4-disc target only"),
    ("{camera: !Rendered {}, target: !Points {}}",
     "target: a rendered camera sees the model's discs, and !Points has none of its own"),
    ("{target: !Points {markers_T: [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]}}",
     "target.markers_T: the markers are collinear"),
    ("{arm: !Simulated {q0: [0.0, 1.0]}}", "arm.q0: needs 7 joint angles"),
    ("{arm: !Robot {}}", "arm: unknown type !Robot; choose from !Simulated, !FreeFlying, "
                         "!FromModel"),
    ("{arm: {time_step: 0.5}}", r"arm.time_step: must be between 1e-05 and 0.01 s"),
    ("{duration: -1.0}", "duration: must be a positive finite number"),
    ("{A: {l1: -5.0}}", "A: focal terms must be positive"),
    ("{A_hat: {phi: 3.5}}", r"A_hat: phi must lie in \(0, pi\)"),
    ("{teacher: !Zooming {A_star: {phi: 3.2}}}", r"teacher.A_star: phi must lie in \(0, pi\)"),
    ("{converged_e_v: 0.0}", "converged_e_v: must be a positive finite number"),
    ("{arm: {q0: [9, 0, 0, 0, 0, 0, 0]}}", None),  # in range for the schema, not for the arm
    ("[1, 2]", "the top level must be a mapping"),
    ("{duration: [1}", "YAML syntax error at line 1"),
])
def test_bad_scenarios_are_refused_with_the_field_named(text, match):
    if match is None:  # the arm's limits are checked when the diagram is built
        from tbz_drake.builder import build_diagram

        with pytest.raises(ValueError, match=r"arm.q0: joint 1 is 9.000 rad, outside"):
            build_diagram(scenario_of(text))
        return
    with pytest.raises(ValueError, match=match) as caught:
        scenario_of(text)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("old, new", [
    ("{mode: tbs}", "teacher: !Showing {}"),
    ("{mode: tbz}", "teacher: !Zooming {}"),
    ("{controller: ibvs}", "controller: !Ibvs {}"),
    ("{controller: ibvs, baseline_gain: 0.8}", "controller: !Ibvs {gain: 0.8}"),
    ("{refine: none}", "controller: !Tbz {refine: !NoRefine {}}"),
    ("{depth_estimate: adaptive}", "controller: !Tbz {depth: !AdaptiveDepth {}}"),
    ("{depth_adaptation: {band: 2}}", "controller: !Tbz {depth: !AdaptiveDepth {band: 2}}"),
    ("{noise_px: 0.5, seed: 3}", "camera: !Ideal {noise_px: 0.5, seed: 3}"),
    ("{camera: rendered}", "camera: !Rendered {}"),
    ("{features: klt}", "camera: !Rendered {extractor: !Klt {}}"),
    ("{q0: [0, 0, 0, 0, 0, 0, 0]}", "arm: !Simulated {q0: [0, 0, 0, 0, 0, 0, 0]}"),
    ("{target: grid}", "target: !Grid {}"),
    ("{rotation_estimate: vanishing_points}", "controller: !Tbz {rotation: "
                                              "!VanishingPoints {}}"),
    ("{ibvs_depths: layout}", "controller: !Ibvs {depths: !LayoutDepths {}}"),
])
def test_an_old_flat_key_gets_one_line_with_its_new_spelling(old, new):
    key = old[1:].split(":")[0]
    with pytest.raises(ValueError) as caught:
        scenario_of(old)
    message = str(caught.value)
    assert message.startswith(f"scenario_text: {key}: the old flat form; write {new} "), message
    assert "tbz-drake upgrade FILE" in message and "\n" not in message


OLD_FILE = {"mode": "tbs", "controller": "tbz", "refine": "image",
            "refinement": {"switch_px": 30.0}, "gains": {"lambda_w": 0.8},
            "depth_estimate": "adaptive", "noise_px": 0.5, "seed": 3,
            "feature_faults": [{"marker": 2, "start": 1.0, "end": 2.0}],
            "q_teach": [0.135, 0.419, -0.294, -1.157, 0.173, 1.593, 1.3],
            "q0": [0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 1.6], "time_step": 0.001,
            "Z1_star_hat": 0.7, "duration": 5.0}


def test_upgrade_keeps_every_setting_of_an_old_scenario():
    s = load_scenario(text=schema.flow(upgrade(OLD_FILE)))
    assert s.teacher == Showing(q_teach=OLD_FILE["q_teach"])
    assert s.camera == Ideal(noise_px=0.5, seed=3, faults=s.camera.faults)
    assert (s.camera.faults[0].marker, s.camera.faults[0].end) == (2, 2.0)
    assert s.controller.refine.switch_px == 30.0 and s.controller.gains.lambda_w == 0.8
    assert isinstance(s.controller.depth, AdaptiveDepth)
    assert s.arm.q0 == OLD_FILE["q0"] and s.arm.time_step == 0.001
    assert (s.Z1_star_hat, s.duration) == (0.7, 5.0)
    ibvs = load_scenario(text=schema.flow(upgrade(
        {"controller": "ibvs", "ibvs_interaction": "current", "gains": {"k_n0": 2.0}})))
    assert ibvs.controller == Ibvs(interaction=AtCurrent())  # the TBZ gains did nothing there
    markers = [[-0.05, -0.05, 0], [0.05, -0.05, 0], [0.0, 0.06, 0], [-0.05, 0.05, 0]]
    assert isinstance(load_scenario(text=schema.flow(upgrade({"markers_T": markers}))).target,
                      Points)


def test_an_untagged_choice_keeps_its_type_and_merges_deeply(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("controller: !Ibvs {gain: 0.5, depths: !LayoutDepths {}}\n"
                    "A_hat: {l1: 800, l2: 800}\n")
    s = load_scenario(path, "{controller: {gain: 0.7}, A_hat: {l1: 900}}")
    assert s.controller == Ibvs(gain=0.7, depths=LayoutDepths())
    assert (s.A_hat.l1, s.A_hat.l2) == (900.0, 800.0)
    # A tag of another type starts that type afresh; the same tag merges.
    assert load_scenario(path, "{controller: !Tbz {}}").controller == Tbz()
    assert load_scenario(path, "{controller: !Ibvs {gain: 2}}").controller.depths == LayoutDepths()


def test_merging_returns_a_new_scenario_and_leaves_the_old_one():
    base = Scenario()
    merged = merge_scenario(base, "{camera: !Ideal {noise_px: 1.0}, arm: {q0: [0, 0, 0, 0, 0, "
                                  "0, 0]}}")
    assert base == Scenario() and merged.camera.noise_px == 1.0
    assert merge_scenario(base, {}) == base


@pytest.mark.parametrize("path", sorted(DIAGRAMS.glob("*.yaml")), ids=lambda p: p.name)
def test_a_dumped_scenario_loads_back_equal(path):
    s = load_scenario(path, "{controller: !Hbvs {gain: 0.25}, camera_rate_hz: 25.0}")
    assert load_scenario(text=dump_scenario(s)) == s
    assert load_scenario(text=dump_scenario(s, minimal=True)) == s


def test_every_choice_has_its_default_first_and_the_names_come_from_the_types():
    hints = typing.get_type_hints(Scenario)
    for f in dataclasses.fields(Scenario):
        members = schema.choices_of(hints[f.name])
        if members is not None:  # yaml_dump_typed leaves the first member untagged
            assert type(f.default_factory()) is members[0], f.name
    assert typing.get_args(ControllerChoice) == CONTROLLER_TYPES
    assert typing.get_args(CameraChoice) == CAMERA_TYPES
    assert CONTROLLER_TYPES[0] is Tbz and CAMERA_TYPES[0] is Ideal
    assert set(CONTROLLER_TYPES) == set(ControllerConfig._registry)
    variants = controller_variants()
    known = ["tbz", "tbz_paper", "tbz_model", "tbz_adaptive", "tbz_paper_adaptive", "ibvs",
             "ibvs_layout", "pbvs", "hbvs"]
    # The built-in ones, in their order; a controller added in a module of its own may follow.
    assert [name for name in variants if name in known] == known
    assert list(variants)[:len(known)] == known
    for name, config in variants.items():
        assert isinstance(config, CONTROLLER_TYPES), name
    assert Zooming().label == "teach by zooming"


NEW_MODULES = {
    "controllers": ("hold_still_for_test",
                    "from dataclasses import dataclass\n\n"
                    "from tbz_drake.controllers.base import ControllerConfig\n\n\n"
                    "@dataclass\nclass HoldStill(ControllerConfig):\n"
                    "    \"\"\"Never moves.\"\"\"\n\n    order = 50\n",
                    "from tbz_drake.controllers import CONTROLLER_TYPES, controller_variants\n"
                    "from tbz_drake.scenario import load_scenario\n"
                    "s = load_scenario(text='{controller: !HoldStill {}}')\n"
                    "print([t.__name__ for t in CONTROLLER_TYPES], 'holdstill' in "
                    "controller_variants(), type(s.controller).__name__)\n",
                    (["Tbz", "Ibvs", "Pbvs", "Hbvs"], "HoldStill", "True HoldStill")),
    "cameras": ("pinhole_for_test",
                "from dataclasses import dataclass\n\n"
                "from tbz_drake.cameras.ideal import Ideal\n\n\n"
                "@dataclass\nclass Pinhole(Ideal):\n"
                "    \"\"\"The ideal camera under another name.\"\"\"\n\n    order = 50\n",
                "from tbz_drake.builder import build_diagram\n"
                "from tbz_drake.cameras import CAMERA_TYPES\n"
                "from tbz_drake.scenario import load_scenario\n"
                "s = load_scenario(text='{camera: !Pinhole {noise_px: 0.1}}')\n"
                "build_diagram(s)\n"
                "print([t.__name__ for t in CAMERA_TYPES], type(s.camera).__name__, "
                "s.camera.noise_px)\n",
                (["Ideal", "Rendered", "LcmImages"], "Pinhole", "Pinhole 0.1")),
    "arms": ("teleport_for_test",
             "from dataclasses import dataclass\n\n"
             "from tbz_drake.arms.free_flying import FreeFlying\n\n\n"
             "@dataclass\nclass Teleport(FreeFlying):\n"
             "    \"\"\"The free-flying camera under another name.\"\"\"\n\n    order = 50\n",
             "from tbz_drake.arms import ARM_TYPES\n"
             "from tbz_drake.builder import build_diagram\n"
             "from tbz_drake.scenario import load_scenario\n"
             "s = load_scenario(text='{arm: !Teleport {max_linear_speed: 0.5}}')\n"
             "build_diagram(s)\n"
             "print([t.__name__ for t in ARM_TYPES], type(s.arm).__name__, "
             "s.arm.max_linear_speed)\n",
             (["Simulated", "FreeFlying", "FromModel", "LcmIiwa"], "Teleport", "Teleport 0.5")),
}


@pytest.mark.parametrize("package", sorted(NEW_MODULES))
def test_a_new_module_in_the_package_joins_the_choice_and_the_names(package, tmp_path):
    """A controller, camera model or arm defined in a new module of its package is found: the
    union, the tags the loader accepts and the names all come from the registered types (in a
    fresh interpreter, on a copy of the package with the module in it; the checkout is not
    written)."""
    import ast
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    name, source, probe, (known, new, rest) = NEW_MODULES[package]
    root = Path(__file__).resolve().parents[1]
    for part in ("tbz_drake", "models"):
        shutil.copytree(root / part, tmp_path / part,
                        ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "tbz_drake" / package / f"{name}.py").write_text(source)
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=False, cwd=tmp_path,
                          env={**os.environ, "PYTHONPATH": str(tmp_path)})
    assert done.returncode == 0, done.stderr[-2000:]
    line = done.stdout.strip().split("\n")[-1]
    names, _, tail = line.partition("] ")
    names = ast.literal_eval(names + "]")
    # The built-in types first, in their order, and the new one among the rest.
    assert names[:len(known)] == known and new in names[len(known):], names
    assert tail == rest
