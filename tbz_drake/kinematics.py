"""An arm's kinematics, alone: what the ground truth, the checks and the sweeps need of any arm.

:class:`ArmKinematics` holds an arm-only ``MultibodyPlant(0.0)`` (never simulated) and the frame
the camera is mounted on (the flange, E): E's pose at a configuration, the camera's, the limits,
the flange Jacobian's smallest singular value and inverse kinematics. Each arm type
(:mod:`tbz_drake.arms`) makes one: the iiwa-like arm (:func:`iiwa_like`), an arm from a model
file (:func:`from_model`), or a free body (:func:`free_body`, the free-flying camera).

Positions are the plant's own (``plant.num_positions()``): joint angles for a jointed arm, and
for a free body a unit quaternion then a translation.
"""

import functools
import threading
from pathlib import Path

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, SpatialInertia
from pydrake.solvers import Solve


def _models_dir():
    """``models/`` of a source checkout, else the installed ``tbz_drake_models`` package."""
    checkout = Path(__file__).resolve().parents[1] / "models"
    if (checkout / "package.xml").is_file():
        return checkout
    import tbz_drake_models  # installed without the checkout: only then is it needed

    return Path(tbz_drake_models.__file__).resolve().parent


MODELS = _models_dir()
#: The iiwa-like arm of ``arm: !Simulated`` and ``!LcmIiwa``.
IIWA_URL = "package://tbz_drake_models/iiwa_like.urdf"
IIWA_BASE = "iiwa_link_0"
IIWA_FLANGE = "iiwa_link_ee"
#: The free-flying camera's body: it is the flange E, and the camera sits at ``X_EC`` on it.
FREE_BODY = "free_flange"


def add_parser(plant):
    """A parser of ``plant`` that knows the ``tbz_drake_models`` package."""
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
    return parser


def add_model(plant, model, base_frame, X_WB=None):
    """Add the arm ``model`` (a ``package://`` URL or a file path) to ``plant`` with its
    ``base_frame`` welded to the world (at ``X_WB``, default the origin); returns its model
    instance. Raises ``ValueError`` for a model that cannot be read or has no such frame."""
    parser = add_parser(plant)
    try:
        if model.startswith("package://"):
            instances = parser.AddModels(url=model)
        else:
            instances = parser.AddModels(file_name=str(model))
    except RuntimeError as error:
        raise ValueError(f"cannot read the arm model {model}: "
                         f"{' '.join(str(error).split())[:300]}") from None
    if len(instances) != 1:
        raise ValueError(f"the arm model {model} holds {len(instances)} models, not one")
    arm = instances[0]
    if not plant.HasFrameNamed(base_frame, arm):
        raise ValueError(f"the arm model {model} has no frame {base_frame!r}")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base_frame, arm),
                     RigidTransform() if X_WB is None else X_WB)
    return arm


def add_free_body(plant, name=FREE_BODY):
    """A free body ``name`` in ``plant`` (a small camera housing to see in Meshcat, no
    collision geometry); returns its model instance."""
    instance = plant.AddModelInstance(name)
    body = plant.AddRigidBody(name, instance,
                              SpatialInertia.SolidBoxWithMass(0.1, 0.05, 0.05, 0.05))
    if plant.geometry_source_is_registered():
        plant.RegisterVisualGeometry(body, RigidTransform([0.03, 0.0, 0.0]),
                                     Box(0.08, 0.05, 0.05), "housing",
                                     np.array([0.2, 0.2, 0.25, 1.0]))
    return instance


class ArmKinematics:
    """An arm alone, for its kinematics: an arm-only ``MultibodyPlant(0.0)`` and its flange.

    Parameters
    ----------
    plant : MultibodyPlant
        Finalized; holds only the arm (its base welded to the world, or one free body).
    flange_frame : str
        The frame the camera is mounted on (E).
    """

    def __init__(self, plant, flange_frame):
        self.plant = plant
        self.flange = plant.GetFrameByName(flange_frame)
        self.flange_name = flange_frame
        self.num_positions = plant.num_positions()
        self.num_velocities = plant.num_velocities()
        self.lower = plant.GetPositionLowerLimits()
        self.upper = plant.GetPositionUpperLimits()
        self.v_max = plant.GetVelocityUpperLimits()
        self.free = self.num_positions != self.num_velocities
        self._scratch = threading.local()  # a plant context per thread

    def _context_at(self, q):
        context = getattr(self._scratch, "context", None)
        if context is None:
            context = self._scratch.context = self.plant.CreateDefaultContext()
        self.plant.SetPositions(context, np.asarray(q, dtype=float))
        return context

    def flange_pose(self, q):
        """``X_WE`` (4x4) at positions ``q``."""
        return self.plant.CalcRelativeTransform(self._context_at(q), self.plant.world_frame(),
                                                self.flange).GetAsMatrix4()

    def camera_pose(self, q, X_EC):
        """``X_WC`` (4x4) of a camera at ``X_EC`` (4x4) on the flange, at positions ``q``."""
        return self.flange_pose(q) @ np.asarray(X_EC, dtype=float)

    def smallest_singular_value(self, q):
        """The flange Jacobian's smallest singular value at ``q`` (rows ``[w; v]`` in E)."""
        J = self.plant.CalcJacobianSpatialVelocity(
            self._context_at(q), JacobianWrtVariable.kV, self.flange, np.zeros(3),
            self.plant.world_frame(), self.flange)
        return float(np.linalg.svd(J, compute_uv=False)[-1])

    def outside_limits(self, q, tolerance=1e-9):
        """The indices of the positions of ``q`` outside the limits."""
        q = np.asarray(q, dtype=float)
        return np.flatnonzero((q < self.lower - tolerance) | (q > self.upper + tolerance))

    def reach(self, X_WE, q_init, margin=0.0):
        """``(reachable, q)``: whether the flange can be put at ``X_WE`` (4x4) within the
        limits shrunk by ``margin`` [rad], within 0.1 mm and 1 mrad; Drake's
        ``InverseKinematics`` from ``q_init``."""
        X_WE = RigidTransform(np.asarray(X_WE, dtype=float))
        if self.free:  # a free body is anywhere at once
            q = np.asarray(q_init, dtype=float).copy()
            q[:4] = X_WE.rotation().ToQuaternion().wxyz()
            q[4:7] = X_WE.translation()
            return True, q
        ik = InverseKinematics(self.plant, with_joint_limits=False)
        world = self.plant.world_frame()
        p = X_WE.translation()
        ik.AddPositionConstraint(self.flange, np.zeros(3), world, p - 1e-4, p + 1e-4)
        ik.AddOrientationConstraint(world, X_WE.rotation(), self.flange, RotationMatrix(), 1e-3)
        q = ik.q()
        lower, upper = self.lower + margin, self.upper - margin
        ik.prog().AddBoundingBoxConstraint(lower, upper, q)
        result = Solve(ik.prog(), np.clip(np.asarray(q_init, dtype=float), lower, upper))
        return bool(result.is_success()), result.GetSolution(q)


@functools.lru_cache(maxsize=1)
def iiwa_like():
    """The iiwa-like arm (models/iiwa_like.urdf), flange ``iiwa_link_ee``."""
    plant = MultibodyPlant(0.0)
    add_model(plant, IIWA_URL, IIWA_BASE)
    plant.Finalize()
    return ArmKinematics(plant, IIWA_FLANGE)


@functools.lru_cache(maxsize=8)
def from_model(model, base_frame, flange_frame):
    """An arm from a model file or ``package://`` URL, ``base_frame`` welded to the world,
    the camera on ``flange_frame``. Raises ``ValueError`` naming what is wrong."""
    plant = MultibodyPlant(0.0)
    arm = add_model(plant, model, base_frame)
    if not plant.HasFrameNamed(flange_frame, arm):
        raise ValueError(f"the arm model {model} has no frame {flange_frame!r}")
    plant.Finalize()
    if plant.num_positions() == 0:
        raise ValueError(f"the arm model {model} has no joints")
    if plant.num_positions() != plant.num_velocities():
        raise ValueError(f"the arm model {model} has a floating joint; weld its base "
                         f"({base_frame})")
    return ArmKinematics(plant, flange_frame)


@functools.lru_cache(maxsize=1)
def free_body():
    """A free body: the free-flying camera's flange (7 positions: quaternion, then xyz)."""
    plant = MultibodyPlant(0.0)
    add_free_body(plant)
    plant.Finalize()
    return ArmKinematics(plant, FREE_BODY)
