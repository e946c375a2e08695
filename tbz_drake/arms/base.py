"""What every arm type provides (:class:`ArmConfig`) and returns (:class:`ArmSocket`)."""

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from tbz_drake.config import Registered
from tbz_drake.scene import add_scene


@dataclass
class ArmSocket:
    """What an arm's factory added, as ports of the builder's diagram: the arm's socket.

    The builder connects the controller's twist to ``w_E`` and ``v_E`` and reads the rest; it
    never asks which arm it has.
    """

    w_E: object
    """Input: the commanded angular velocity of the flange E in W, expressed in E [rad/s]."""
    v_E: object
    """Input: the commanded linear velocity of E, expressed in E [m/s]."""
    X_WE: object
    """Output: E's measured pose in W (16, row-major)."""
    state: object
    """Output: the arm's measured ``[q, v]`` (the plant's positions and velocities)."""
    bound: object
    """Output: which limits held the commanded motion this frame, one flag per
    :data:`tbz_drake.control.joint_qp.CONSTRAINTS` (position, velocity, acceleration,
    visibility)."""
    inputs: dict = field(default_factory=dict)
    """Inputs beyond the twist, by the name of the output that feeds them (``pixels`` and
    ``valid`` of the on-board camera, for a mapper that keeps the features in view)."""
    link: object = None
    """Output: the link's health where the arm is behind one (``[held, silent s, status
    messages]``), else None."""
    systems: dict = field(default_factory=dict)
    """The arm's systems by name, for a caller that wants to look inside."""


class ArmConfig(Registered):
    """Base of the arm config types; subclasses register themselves
    (:class:`~tbz_drake.config.Registered`), and ``order`` sorts them in
    :data:`~tbz_drake.arms.ARM_TYPES` (the default first).

    An arm type says what the arm is (:meth:`kinematics`, the arm alone, for the ground truth
    and the checks), where it starts (``q0``, in the arm's own terms: :meth:`positions_of`
    turns them into the plant's positions), builds the scene it lives in (:meth:`make_scene`)
    and adds itself to the diagram (:meth:`add_to`), returning an :class:`ArmSocket`.
    """

    _registry: ClassVar[list] = []

    #: Whether the arm is simulated in this process: it can be swept, shown in Meshcat and run
    #: faster than real time. An arm behind a link (LCM) lives elsewhere, in real time.
    in_process = True
    #: Whether the arm is behind a link (a bus): its scene holds no plant to place a camera on,
    #: so the cameras' images must come over the link too (a camera model whose ``over_link``).
    behind_link = False

    def check(self, scenario, name="arm"):
        """Raise ``ValueError`` naming the first invalid field (of this type, or of the
        scenario where this arm cannot serve it)."""

    def kinematics(self):
        """The arm alone (:class:`~tbz_drake.kinematics.ArmKinematics`)."""
        raise NotImplementedError

    def positions_of(self, values, name="arm.q0"):
        """The plant's positions for ``values`` in the arm's own terms (``q0``, a teacher's
        ``q_teach``): by default joint angles, one a position. Raises ``ValueError`` naming
        ``name`` for values of the wrong length or not finite."""
        n = self.kinematics().num_positions
        values = np.asarray(values, dtype=float).reshape(-1)
        if len(values) != n:
            raise ValueError(f"{name}: needs {n} joint angles, got {len(values)}")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name}: contains a non-finite value")
        return values

    def start_positions(self):
        """The plant's positions at the start (``q0``)."""
        return self.positions_of(self.q0, "arm.q0")

    def default_teach(self):
        """The configuration, in the arm's own terms, where teach by showing takes its image
        when the teacher names none; None where the arm has no default (then the teacher must
        name one)."""
        return None

    def draw_start(self, rng, amount):
        """A start near ``q0`` for a sweep's trial, in the arm's own terms: each joint moved by
        up to ``amount`` [rad] (drawn from ``rng``)."""
        q0 = np.asarray(self.q0, dtype=float)
        return [float(x) for x in q0 + rng.uniform(-amount, amount, len(q0))]

    def make_scene(self, builder, scenario, **link):
        """The scene the arm lives in (:class:`~tbz_drake.scene.Scene`): by default the
        scene's plant simulated in the diagram with this arm in it
        (:func:`~tbz_drake.scene.add_scene`). ``link`` holds the options of an arm behind a
        link (its bus, the measured start, offline); others ignore them."""
        return add_scene(builder, scenario)

    def stand_in(self):
        """For an arm behind a link: the in-process arm that a station simulates in its place
        (:mod:`tbz_drake.station`); None for an arm simulated here."""
        return None

    def add_station_driver(self, builder, scene, lcm):
        """For an arm behind a link: the far end of the link in a station, on the stand-in's
        ``scene`` (commands in, status out over ``lcm``); returns ``{name: output port}`` of
        counts to report."""
        raise NotImplementedError(f"!{type(self).__name__} is not behind a link")

    def add_model(self, plant):
        """Add the arm's models to the scene's ``plant`` (before it is finalized); returns its
        model instance."""
        raise NotImplementedError

    def add_to(self, builder, scene):
        """Add the arm's systems to ``builder`` on ``scene``; returns an :class:`ArmSocket`."""
        raise NotImplementedError

    @property
    def label(self):
        """A short name for summaries."""
        return type(self).__name__
