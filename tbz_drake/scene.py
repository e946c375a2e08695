"""The scene and its geometry: the arm, the target on its stand, and where the cameras and
markers are. Shared by the diagram builder and everything that needs the ground truth of a run
(teachers, figures, pictures, sweeps)."""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import BodyIndex

from tbz_drake.config import Pose
from tbz_drake.geometry import rotation_from_axis_angle
from tbz_drake.kinematics import MODELS, add_parser
from tbz_drake.vision.camera import project_points
from tbz_drake.vision.realizability import best_camera_pose

__all__ = ["MODELS", "Rig", "Scene", "add_parser", "add_scene", "add_scene_models",
           "body_poses_at", "check_geometry", "desired_depth", "desired_pixels", "goal_reachable",
           "marker_positions", "onboard_camera_pose", "teach_floor", "tilted_target",
           "true_image_errors"]

#: Bar directions of models/vp_rig.sdf in the rig frame: x, y, z and (1, 1, 1)/sqrt(3).
VP_DIRECTIONS = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                 [0.5773502691896258, 0.5773502691896258, 0.5773502691896258]]


def body_poses_at(plant, q):
    """The plant's body poses (world frame) with the arm at ``q`` (the plant's positions)."""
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
    """What every factory may need: the scenario, the scene's plant and its handles, and the
    ports that tell where the arm is (whoever moves it).

    ``plant`` holds the arm, the target on its stand and whatever else the scene has. It is
    simulated in the diagram for a jointed arm; for an arm moved kinematically (a free-flying
    camera) it is outside the diagram, only posed, and the arm's own systems give
    ``body_poses`` and ``state``. An arm behind a link has no scene plant here (``plant`` is
    None) but a bus, ``lcm``, and the measured ``start``.
    """

    scenario: object
    plant: object
    scene_graph: object
    arm: object
    """The arm's model instance in ``plant``."""
    rig: Rig = None
    """The vanishing-point rig, when the controller asked for one."""
    body_poses: object = None
    """Output: every body's pose in W, in the plant's body order."""
    state: object = None
    """Output: the arm's ``[q, v]``."""
    lcm: object = None
    """The bus of an arm behind a link (LCM), else None."""
    start: np.ndarray = None
    """The measured start of an arm behind a link, else None."""
    poser: object = None
    """``poser(root_context, q)`` puts the arm at ``q`` in a context of the diagram, where the
    plant is not simulated in it (None: the plant's positions are set)."""
    parts: dict = field(default_factory=dict)
    """Systems the arm added with its scene, by name, for its own ``add_to``."""

    @property
    def flange(self):
        """The index of the body the flange frame E is fixed to."""
        return self._flange_frame().body().index()

    def _flange_frame(self):
        name = self.scenario.arm.kinematics().flange_name
        return self.plant.GetFrameByName(name, self.arm)

    def mount(self, X_EC):
        """``X_BC`` (a ``RigidTransform``) of a camera at ``X_EC`` (a ``RigidTransform``) on the
        flange E, in the frame of the flange's body B (``X_BE X_EC``)."""
        X_BE = self._flange_frame().GetFixedPoseInBodyFrame()
        return X_EC if X_BE.IsExactlyIdentity() else X_BE @ X_EC

    @property
    def plate(self):
        """The target plate body's index."""
        return self.plant.GetBodyByName("plate").index()

    def set_positions(self, root_context, q):
        """Put the arm at ``q`` (the plant's positions) in ``root_context``, a context of the
        diagram the scene was built in."""
        if self.poser is not None:
            self.poser(root_context, q)
        else:
            self.plant.SetPositions(self.plant.GetMyContextFromRoot(root_context), self.arm,
                                    np.asarray(q, dtype=float))


def add_scene_models(plant, scenario):
    """Add the scene's models to ``plant`` and finalize it: the arm (``scenario.arm``'s
    ``add_model``), the target on its stand, an occluder if there is one, and the
    vanishing-point rig when the controller asks for it. Returns ``(arm instance, rig)``."""
    s = scenario
    arm = s.arm.add_model(plant)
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
    plant.set_name("plant")
    return arm, rig


def add_scene(builder, scenario):
    """The scene of ``scenario`` with its plant simulated in the diagram (a :class:`Scene`):
    :func:`add_scene_models` on a discrete plant of the arm's ``time_step``, the arm at its
    start."""
    s = scenario
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, s.arm.time_step)
    arm, rig = add_scene_models(plant, s)
    plant.SetDefaultPositions(arm, s.arm.start_positions())
    scene_graph.set_name("scene_graph")
    return Scene(s, plant, scene_graph, arm, rig, body_poses=plant.get_body_poses_output_port(),
                 state=plant.get_state_output_port(arm))


def check_geometry(scenario):
    """Raise ``ValueError`` naming the field when ``scenario`` cannot start: a joint angle
    outside the arm's limits, or the target behind or outside the image of a camera that must
    see it (the on-board camera at the start, and the teacher's camera when it takes the
    desired image)."""
    s = scenario
    kinematics = s.arm.kinematics()
    lower, upper = kinematics.lower, kinematics.upper
    joints = {"arm.q0": s.arm.start_positions(), **s.teacher.arm_poses(s)}
    for name, q in joints.items():
        bad = kinematics.outside_limits(q)
        if bad.size:
            k = bad[0]
            raise ValueError(f"{name}: joint {k + 1} is {q[k]:.3f} rad, outside its limits "
                             f"[{lower[k]:.3f}, {upper[k]:.3f}]")
    p_WM = marker_positions(s)
    teach = s.teacher.teach_view(s)
    views = [("arm.q0", onboard_camera_pose(s, joints["arm.q0"]), s.A.matrix(),
              "the on-board camera"),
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


def onboard_camera_pose(scenario, q):
    """``X_WC`` (4x4) of ``scenario``'s on-board camera (true ``X_EC``) with the arm at ``q``
    (the plant's positions)."""
    return scenario.arm.kinematics().camera_pose(q, scenario.X_EC.matrix())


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
    the arm's start (within 0.1 mm and 1 mrad; a free-flying camera reaches anywhere).
    Returns ``(reachable, q)``."""
    X_WE = np.asarray(X_WC_goal) @ np.linalg.inv(scenario.X_EC.matrix())
    return scenario.arm.kinematics().reach(X_WE, scenario.arm.start_positions(), margin)
