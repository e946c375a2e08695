"""The scene and its geometry: the arm, the target on its stand, and where the cameras and
markers are. Shared by the diagram builder and everything that needs the ground truth of a run
(teachers, figures, pictures, sweeps)."""

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.solvers import Solve

from tbz_drake.config import Pose
from tbz_drake.geometry import rotation_from_axis_angle
from tbz_drake.vision.camera import project_points
from tbz_drake.vision.realizability import best_camera_pose


def _models_dir():
    """``models/`` of a source checkout, else the installed ``tbz_drake_models`` package."""
    checkout = Path(__file__).resolve().parents[1] / "models"
    if (checkout / "package.xml").is_file():
        return checkout
    import tbz_drake_models  # installed without the checkout: only then is it needed

    return Path(tbz_drake_models.__file__).resolve().parent


MODELS = _models_dir()
ARM_URL = "package://tbz_drake_models/iiwa_like.urdf"
FLANGE = "iiwa_link_ee"

#: Bar directions of models/vp_rig.sdf in the rig frame: x, y, z and (1, 1, 1)/sqrt(3).
VP_DIRECTIONS = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                 [0.5773502691896258, 0.5773502691896258, 0.5773502691896258]]


def add_parser(plant):
    """A parser of ``plant`` that knows the ``tbz_drake_models`` package."""
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
    return parser


def add_arm(plant):
    """The iiwa-like arm, base welded to the world; returns its model instance."""
    arm = add_parser(plant).AddModels(url=ARM_URL)[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("iiwa_link_0", arm))
    return arm


def make_control_plant():
    """An arm-only plant for the controllers (Jacobians, inverse dynamics)."""
    plant = MultibodyPlant(0.0)
    add_arm(plant)
    plant.Finalize()
    return plant


def body_poses_at(plant, q):
    """The plant's body poses (world frame) with the arm at ``q``."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return [plant.EvalBodyPoseInWorld(context, plant.get_body(BodyIndex(index)))
            for index in range(plant.num_bodies())]


class Rig(NamedTuple):
    """The vanishing-point rig in the scene (models/vp_rig.sdf)."""

    body: BodyIndex
    directions_B: list
    """Its bars' directions in its frame (:data:`VP_DIRECTIONS`)."""


@dataclass
class Scene:
    """What every factory may need: the scenario, the plant and its handles."""

    scenario: object
    plant: object
    scene_graph: object
    arm: object
    """The arm's model instance."""
    rig: Rig = None
    """The vanishing-point rig, when the controller asked for one."""

    @property
    def flange(self):
        """The flange body's index."""
        return self.plant.GetBodyByName(FLANGE, self.arm).index()

    @property
    def plate(self):
        """The target plate body's index."""
        return self.plant.GetBodyByName("plate").index()


def add_scene(builder, scenario):
    """The plant and scene graph of ``scenario`` (a :class:`Scene`): the arm at its start pose,
    the target on its stand, an occluder if there is one, and the vanishing-point rig when the
    controller asks for it."""
    s = scenario
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, s.arm.time_step)
    arm = add_arm(plant)
    parser = add_parser(plant)
    target = parser.AddModels(url=f"package://tbz_drake_models/{s.target.model}")[0]
    stand = parser.AddModels(url="package://tbz_drake_models/stand.sdf")[0]
    X_WT = s.X_WT.transform()
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("plate", target), X_WT)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", stand),
                     X_WT @ RigidTransform([0.0, 0.0, -0.01]))
    if s.occluder is not None:
        ball = parser.AddModels(url="package://tbz_drake_models/occluder.sdf")[0]
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("ball", ball),
                         s.occluder.transform())
    rig = None
    X_WV = s.controller.vanishing_point_rig()
    if X_WV is not None:
        model = parser.AddModels(url="package://tbz_drake_models/vp_rig.sdf")[0]
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("rig", model),
                         X_WV.transform())
    plant.Finalize()
    if X_WV is not None:
        rig = Rig(plant.GetBodyByName("rig").index(), VP_DIRECTIONS)
    plant.SetDefaultPositions(arm, np.asarray(s.arm.q0, dtype=float))
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    return Scene(s, plant, scene_graph, arm, rig)


def check_geometry(scenario, plant, arm):
    """Raise ``ValueError`` naming the field when ``scenario`` cannot start: a joint angle
    outside the arm's limits, or the target behind or outside the image of a camera that must
    see it (the on-board camera at the start, and the teacher's camera when it takes the
    desired image)."""
    s = scenario
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    joints = {"arm.q0": s.arm.q0, **s.teacher.arm_poses()}
    for name, values in joints.items():
        q = np.asarray(values, dtype=float)
        bad = np.flatnonzero((q < lower - 1e-9) | (q > upper + 1e-9))
        if bad.size:
            k = bad[0]
            raise ValueError(f"{name}: joint {k + 1} is {q[k]:.3f} rad, outside its limits "
                             f"[{lower[k]:.3f}, {upper[k]:.3f}]")
    p_WM = marker_positions(s)
    teach = s.teacher.teach_view(s)
    views = [("arm.q0", onboard_camera_pose(s, s.arm.q0), s.A.matrix(), "the on-board camera"),
             (teach.name, teach.X_WC, teach.A, teach.description)]
    for name, X_WC, A, what in views:
        X_CW = np.linalg.inv(X_WC)
        p_CM = p_WM @ X_CW[:3, :3].T + X_CW[:3, 3]
        depth = p_CM[:, 2]
        if depth.min() <= 1e-6:
            k = int(depth.argmin())
            raise ValueError(f"{name}: the target is behind {what} (marker {k + 1} at depth "
                             f"{depth[k]:.3f} m)")
        uv = (p_CM / depth[:, None]) @ A.T
        outside = ((uv[:, 0] < 0) | (uv[:, 0] > s.image_width) | (uv[:, 1] < 0)
                   | (uv[:, 1] > s.image_height))
        if outside.any():
            k = int(np.flatnonzero(outside)[0])
            raise ValueError(f"{name}: marker {k + 1} is outside the {s.image_width}x"
                             f"{s.image_height} image of {what} (u = {uv[k, 0]:.1f}, "
                             f"v = {uv[k, 1]:.1f} px)")


def marker_positions(scenario):
    """``p_WM`` (N, 3) of the target's markers."""
    X_WT = scenario.X_WT.matrix()
    return np.asarray(scenario.target.markers_T) @ X_WT[:3, :3].T + X_WT[:3, 3]


def camera_pose(plant, arm, q, X_EC):
    """``X_WC`` (4x4) of the on-board camera with the arm at ``q``."""
    flange = plant.GetBodyByName(FLANGE, arm).index()
    return body_poses_at(plant, q)[flange].GetAsMatrix4() @ X_EC


@functools.lru_cache(maxsize=1)
def _control_plant():
    return make_control_plant()


def onboard_camera_pose(scenario, q):
    """``X_WC`` (4x4) of ``scenario``'s on-board camera (true ``X_EC``) with the arm at ``q``."""
    plant = _control_plant()
    return camera_pose(plant, plant.GetModelInstanceByName("iiwa_like"), q,
                       scenario.X_EC.matrix())


def desired_depth(scenario):
    """``Z1*`` [m]: the depth of point 1 at the goal (the teacher's ground truth), which
    ``Z1_star_hat`` estimates (eq. 59)."""
    X_WC = scenario.teacher.ground_truth(scenario).X_WC_goal
    p_W1 = marker_positions(scenario)[0]
    return float((np.linalg.solve(X_WC, np.r_[p_W1, 1.0]))[2])


def desired_pixels(scenario):
    """``(N, 2)`` noise-free desired image: the teaching camera's projection of the markers."""
    view = scenario.teacher.teach_view(scenario)
    return project_points(marker_positions(scenario), view.X_WC, view.A)[0]


def teach_floor(scenario, recorded, X_WC_init):
    """``(floor [px RMS], X_WC)``: the pose that best fits the ``recorded`` desired image (N, 2),
    from ``X_WC_init``, and its noise-free image error against the exact desired image -- what
    a perfect controller would reach with that desired image."""
    p_WM = marker_positions(scenario)
    A = scenario.A.matrix()
    X_WC, _ = best_camera_pose(p_WM, A, np.asarray(recorded, dtype=float), X_WC_init)
    error = project_points(p_WM, X_WC, A)[0] - desired_pixels(scenario)
    return float(np.sqrt(np.mean(np.sum(error * error, axis=1)))), X_WC


def true_image_errors(scenario, q_series, desired=None):
    """``(T, N)`` distances [px] between the noise-free projection of the markers with the arm
    at each ``q`` and the noise-free desired image (``desired``, default
    :func:`desired_pixels`). Unlike ``e_p`` these carry no measurement noise."""
    s = scenario
    p_WM = marker_positions(s)
    desired = desired_pixels(s) if desired is None else np.asarray(desired, dtype=float)
    out = []
    for q in np.asarray(q_series, dtype=float):
        X_WC = onboard_camera_pose(s, q)
        out.append(np.linalg.norm(project_points(p_WM, X_WC, s.A.matrix())[0] - desired, axis=1))
    return np.asarray(out)


def tilted_target(scenario, tilt_deg, azimuth_deg, yaw_deg):
    """``scenario.X_WT`` turned by ``yaw_deg`` about the vertical, then tilted by ``tilt_deg``
    about the horizontal axis at ``azimuth_deg`` from world x (a ``Pose``; the sweep's
    ``--tilt``)."""
    a = np.radians(azimuth_deg)
    R = (rotation_from_axis_angle(np.array([np.cos(a), np.sin(a), 0.0]), np.radians(tilt_deg))
         @ rotation_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(yaw_deg))
         @ scenario.X_WT.matrix()[:3, :3])
    rpy = np.degrees(RollPitchYaw(RotationMatrix(R)).vector())
    return Pose(list(scenario.X_WT.xyz), [float(x) for x in rpy])


def goal_reachable(scenario, X_WC_goal, margin=0.0):
    """Whether the arm can put the on-board camera (true ``X_EC``) at ``X_WC_goal``: Drake's
    ``InverseKinematics`` on the arm's joint limits (shrunk by ``margin`` [rad]), started at
    ``scenario.arm.q0`` (within 0.1 mm and 1 mrad). Returns ``(reachable, q)``."""
    plant = _control_plant()
    X_WE = RigidTransform(np.asarray(X_WC_goal) @ np.linalg.inv(scenario.X_EC.matrix()))
    ik = InverseKinematics(plant, with_joint_limits=False)
    flange = plant.GetFrameByName(FLANGE)
    world = plant.world_frame()
    p = X_WE.translation()
    ik.AddPositionConstraint(flange, np.zeros(3), world, p - 1e-4, p + 1e-4)
    ik.AddOrientationConstraint(world, X_WE.rotation(), flange, RotationMatrix(), 1e-3)
    q = ik.q()
    lower = plant.GetPositionLowerLimits() + margin
    upper = plant.GetPositionUpperLimits() - margin
    ik.prog().AddBoundingBoxConstraint(lower, upper, q)
    result = Solve(ik.prog(), np.clip(np.asarray(scenario.arm.q0, dtype=float), lower, upper))
    return bool(result.is_success()), result.GetSolution(q)
