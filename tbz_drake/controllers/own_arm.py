"""The controller in a diagram of one's own: :func:`add_tbz_controller`, the whole chain from
pixels to torques for any arm (its arm-only plant and its flange frame), for a user who builds the
rest of the diagram in Python (docs/getting-started.md, "To servo your own arm").

A scenario's arm needs none of this: ``arm: !FromModel {...}`` (:mod:`tbz_drake.arms`) runs any
arm from its model file with the whole loop.
"""

from dataclasses import dataclass

import numpy as np

from tbz_drake.arms.chain import KD, KP, ArmPorts, add_twist_to_arm
from tbz_drake.controllers.base import Calibration
from tbz_drake.controllers.tbz import Tbz


@dataclass
class TbzControllerPorts(ArmPorts):
    """What :func:`add_tbz_controller` added, and the ports to wire."""

    controller: object = None
    """The controller's :class:`~tbz_drake.controllers.socket.ControllerSocket`."""

    @property
    def pixels(self):
        """Input: the on-board camera's pixels (2N)."""
        return self.controller.input("pixels")

    @property
    def valid(self):
        """Input: their yes/no flags (N)."""
        return self.controller.input("valid")

    @property
    def p_star(self):
        """Input: the desired pixels (2N)."""
        return self.controller.input("p_star")

    @property
    def recorded(self):
        """Input: yes once ``p_star`` holds the desired image."""
        return self.controller.input("recorded")


def add_tbz_controller(builder, *, control_plant, frame_E, markers_T, A_hat, R_EC_hat,
                       Z1_star_hat, q0, config=None, p_EC_hat=(0.0, 0.0, 0.0),
                       camera_rate_hz=30.0, control_rate_hz=30.0, time_step=2e-3, kp=KP,
                       kd=KD, teach_frames=1):
    """Add the teach-by-zooming controller to ``builder``, for any arm: the controller
    ``config`` (a :class:`~tbz_drake.controllers.tbz.Tbz`, by default with the precision stage)
    for the target layout ``markers_T``, then :func:`add_twist_to_arm` (Jacobian of ``frame_E``
    in ``control_plant``, an arm-only plant; the joint-velocity integrator starts at ``q0``;
    inverse-dynamics gains ``kp``, ``kd``). ``A_hat``, ``R_EC_hat`` and ``p_EC_hat`` are the
    estimates of the camera's intrinsics and its pose in ``frame_E``; ``teach_frames`` how many
    frames the desired image averages (its noise sets the image law's damping).

    Returns :class:`TbzControllerPorts`: connect the camera to ``pixels`` and ``valid``, a
    desired image to ``p_star`` and ``recorded``, and the arm with
    :meth:`TbzControllerPorts.connect_arm`.
    """
    X_EC_hat = np.eye(4)
    X_EC_hat[:3, :3] = np.asarray(R_EC_hat, dtype=float)
    X_EC_hat[:3, 3] = np.asarray(p_EC_hat, dtype=float)
    socket = (config or Tbz()).build(Calibration(
        np.asarray(markers_T, dtype=float), np.asarray(A_hat, dtype=float), X_EC_hat,
        float(Z1_star_hat), float(camera_rate_hz), int(teach_frames)))
    builder.AddSystem(socket.diagram)
    arm = add_twist_to_arm(builder, control_plant=control_plant, frame_E=frame_E,
                           w_E=socket.output("w_E"), v_E=socket.output("v_E"), q0=q0,
                           control_rate_hz=control_rate_hz, time_step=time_step, kp=kp, kd=kd)
    if "X_WE" in socket.inputs:
        builder.Connect(arm.X_WE, socket.input("X_WE"))
    if "stage" in arm.inputs and "stage" in socket.outputs:  # the mapper reroutes near the goal
        builder.Connect(socket.output("stage"), arm.inputs["stage"])
    return TbzControllerPorts(**vars(arm), controller=socket)
