"""``arm: !FreeFlying {...}``: the camera alone, its flange moved by the commanded twist with no
joints, no dynamics and no joint limits
(:class:`~tbz_drake.systems.free_flying_body.FreeFlyingBody`), as ViSP's simulated camera and
the Machine Vision Toolbox's IBVS move theirs: the way to study a control law without an arm.

Its scene's plant holds a free body, the flange E, beside the target; the plant is only posed,
never simulated: the body system's positions go through Drake's
``MultibodyPositionToGeometryPose`` to the scene graph (so rendered cameras and Meshcat see
the body), and its body poses go to the ideal cameras (docs/design.md section 20).
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from tbz_drake.arms.base import ArmConfig, ArmSocket
from tbz_drake.config import check_positive
from tbz_drake.kinematics import add_free_body, free_body
from tbz_drake.phases import Phase, phase_offset
from tbz_drake.scene import Scene, add_scene_models
from tbz_drake.systems.free_flying_body import FreeFlyingBody

#: Where the flange starts by default, ``[x, y, z]`` [m] then roll, pitch, yaw [deg]: where the
#: iiwa-like arm's default ``q0`` puts its flange, so the default runs start alike.
START = (0.503774265789, -0.00396237133887, 0.756530282179,
         -177.937276547, 2.57975115327, 80.1294860312)
#: Where teach by showing takes its image by default: the iiwa-like arm's default teach pose.
TEACH = (0.565226372425, -0.0232302568156, 0.622177812344,
         179.939527819, -3.20747252736, 95.2238093441)
#: How far a sweep moves the start per radian of its ``start`` [m]: the iiwa's joints moved by
#: 0.1 rad move its flange by a few centimetres.
SWEEP_METRES_PER_RAD = 0.5


def pose_values(X):
    """``[x, y, z, roll, pitch, yaw]`` (m, deg) of a pose (4x4): the free body's own terms."""
    X = np.asarray(X, dtype=float)
    rpy = np.degrees(RollPitchYaw(RotationMatrix(X[:3, :3])).vector())
    return [float(x) for x in (*X[:3, 3], *rpy)]


@dataclass
class FreeFlying(ArmConfig):
    """The flange E alone (the camera on it at ``X_EC``), moved by the commanded twist: no
    joints, no dynamics, no joint limits; optionally a top speed."""

    q0: list[float] = field(default_factory=lambda: list(START))
    """The flange's pose at the start: ``[x, y, z]`` [m] in the world, then roll, pitch and yaw
    [deg] (as a ``Pose``'s ``xyz`` and ``rpy_deg``). The default is where ``!Simulated``'s
    default ``q0`` puts the iiwa's flange."""
    max_linear_speed: float | None = None
    """The top linear speed of the flange [m/s] (none by default): a faster command is scaled
    down, keeping its direction."""
    max_angular_speed: float | None = None
    """The top angular speed [rad/s] (none by default)."""

    order = 1

    def check(self, scenario, name="arm"):
        """Raise ``ValueError`` naming the first invalid field."""
        self.positions_of(self.q0, f"{name}.q0")
        for part in ("max_linear_speed", "max_angular_speed"):
            value = getattr(self, part)
            if value is not None:
                check_positive(value, f"{name}.{part}")

    def kinematics(self):
        return free_body()

    def positions_of(self, values, name="arm.q0"):
        """The free body's positions (quaternion, then translation) for ``[x, y, z, roll,
        pitch, yaw]`` (m, deg)."""
        values = np.asarray(values, dtype=float).reshape(-1)
        if len(values) != 6:
            raise ValueError(f"{name}: needs 6 numbers for a free-flying camera: x, y, z [m], "
                             f"roll, pitch, yaw [deg]; got {len(values)}")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name}: contains a non-finite value")
        X = RigidTransform(RollPitchYaw(np.radians(values[3:])), values[:3])
        return np.concatenate([X.rotation().ToQuaternion().wxyz(), X.translation()])

    def default_teach(self):
        return list(TEACH)

    def draw_start(self, rng, amount):
        """A start near ``q0``: each coordinate moved by up to ``amount`` x
        :data:`SWEEP_METRES_PER_RAD` [m], each angle by up to ``amount`` [rad]."""
        q0 = np.asarray(self.q0, dtype=float)
        step = np.r_[np.full(3, amount * SWEEP_METRES_PER_RAD), np.full(3, np.degrees(amount))]
        return [float(x) for x in q0 + rng.uniform(-step, step)]

    def add_model(self, plant):
        return add_free_body(plant)

    def make_scene(self, builder, scenario, **link):
        """The scene's plant posed by the body's positions (not simulated), the free body in it,
        and the body system, :class:`~tbz_drake.systems.free_flying_body.FreeFlyingBody`."""
        s = scenario
        plant = MultibodyPlant(0.0)
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        arm, rig = add_scene_models(plant, s)
        kinematics = self.kinematics()
        X_WE0 = kinematics.flange_pose(self.start_positions())
        flange = plant.GetBodyByName(kinematics.flange_name, arm).index()
        inf = np.inf
        body = builder.AddNamedSystem("free_flying_body", FreeFlyingBody(
            X_WE0=X_WE0, rate_hz=s.camera_rate_hz, offset=phase_offset(Phase.ARM,
                                                                       s.camera_rate_hz),
            max_angular=inf if self.max_angular_speed is None else self.max_angular_speed,
            max_linear=inf if self.max_linear_speed is None else self.max_linear_speed,
            plant=plant, body_index=flange))
        to_pose = builder.AddNamedSystem("body_to_geometry",
                                         MultibodyPositionToGeometryPose(
                                             plant, input_multibody_state=True))
        builder.Connect(body.GetOutputPort("state"), to_pose.get_input_port())
        builder.Connect(to_pose.get_output_port(),
                        scene_graph.get_source_pose_port(plant.get_source_id()))

        def poser(root_context, q):
            body.set_pose(body.GetMyMutableContextFromRoot(root_context),
                          kinematics.flange_pose(q))

        return Scene(s, plant, scene_graph, arm, rig,
                     body_poses=body.GetOutputPort("body_poses"),
                     state=body.GetOutputPort("state"), poser=poser, parts={"body": body})

    def add_to(self, builder, scene):
        """The body system's socket: its twist in, its pose, state and speed flags out."""
        body = scene.parts["body"]
        return ArmSocket(w_E=body.GetInputPort("w_E"), v_E=body.GetInputPort("v_E"),
                         X_WE=body.GetOutputPort("X_WE"), state=body.GetOutputPort("state"),
                         bound=body.GetOutputPort("bound"), systems={"body": body})
