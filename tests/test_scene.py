"""Our own models: iiwa14 kinematics and limits, and the target's markers where the code says."""

import xml.etree.ElementTree as ET

import numpy as np

from tbz_drake.kinematics import IIWA_FLANGE, MODELS, iiwa_like
from tbz_drake.scene import VP_DIRECTIONS
from tbz_drake.targets import DISC_MARKERS_T as DEFAULT_MARKERS_T
from tbz_drake.targets import GRID_MARKERS_T


def test_arm_has_iiwa14_offsets_and_limits():
    plant = iiwa_like().plant
    assert plant.num_positions() == plant.num_actuators() == 7
    np.testing.assert_allclose(plant.GetPositionUpperLimits(),
                               np.radians([170, 120, 170, 120, 170, 120, 175]), atol=1e-5)
    np.testing.assert_allclose(plant.GetPositionLowerLimits(), -plant.GetPositionUpperLimits())
    np.testing.assert_allclose(plant.GetVelocityUpperLimits(),
                               np.radians([85, 85, 100, 75, 130, 135, 135]), atol=1e-5)
    context = plant.CreateDefaultContext()
    X_WE = plant.CalcRelativeTransform(context, plant.world_frame(),
                                       plant.GetFrameByName(IIWA_FLANGE))
    np.testing.assert_allclose(X_WE.translation(), [0.0, 0.0, 0.36 + 0.42 + 0.40 + 0.126],
                               atol=1e-12)
    assert plant.HasBodyNamed("camera_mount")
    masses = [plant.GetBodyByName(f"iiwa_link_{i}").default_mass() for i in range(1, 8)]
    assert all(0.2 < m < 10.0 for m in masses)


def test_target_markers_match_the_scenario_defaults():
    root = ET.parse(MODELS / "target.sdf").getroot()
    colours = set()
    for k, expected in enumerate(DEFAULT_MARKERS_T):
        visual = root.find(f".//visual[@name='marker_{k + 1}']")
        xyz = np.array(visual.find("pose").text.split(), dtype=float)[:3]
        thickness = float(visual.find(".//length").text)
        # The disc's top face is the plane of the marker centres (what the cameras see).
        np.testing.assert_allclose(xyz, np.array(expected) - [0.0, 0.0, thickness / 2])
        colours.add(visual.find(".//diffuse").text)
    assert len(colours) == 4
    # The plate's top lies just below the discs' bottoms, so no rim shows and nothing z-fights.
    plate = root.find(".//visual[@name='plate']")
    z_plate = float(plate.find("pose").text.split()[2])
    height = float(plate.find(".//size").text.split()[2])
    assert -2 * thickness <= z_plate + height / 2 <= -thickness


def test_vp_rig_bars_follow_the_declared_directions():
    from pydrake.math import RollPitchYaw

    root = ET.parse(MODELS / "vp_rig.sdf").getroot()
    bars = root.findall(".//visual")
    assert len(bars) == len(VP_DIRECTIONS) == 4
    for bar, direction in zip(bars, VP_DIRECTIONS, strict=False):
        values = np.array(bar.find("pose").text.split(), dtype=float)
        axis = RollPitchYaw(values[3:]).ToRotationMatrix().matrix()[:, 2]
        assert abs(abs(axis @ direction) - 1.0) < 1e-3
    # No 3 directions coplanar.
    d = np.array(VP_DIRECTIONS)
    for skip in range(4):
        assert abs(np.linalg.det(np.delete(d, skip, axis=0))) > 0.1


def test_grid_target_markers_match_the_model():
    root = ET.parse(MODELS / "target_grid.sdf").getroot()
    centres = []
    for visual in root.findall(".//visual"):
        if visual.get("name", "").startswith("marker"):
            xyz = np.array(visual.find("pose").text.split(), dtype=float)[:3]
            thickness = float(visual.find(".//length").text)
            centres.append(xyz + np.array([0.0, 0.0, thickness / 2]))
    np.testing.assert_allclose(np.array(centres), np.array(GRID_MARKERS_T), atol=1e-9)
