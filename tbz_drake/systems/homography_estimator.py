"""Homography estimation and rotation estimate at the camera's frame rate (eqs. 18-28)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.control.estimator import TbzEstimator, check_directions
from tbz_drake.signals import NO, STATUS, YES, is_yes


class HomographyEstimator(LeafSystem):
    """Estimates ``G`` (eq. 18), ``R_hat_d`` (eq. 25), ``alpha_1`` (eq. 57) and the plane normal
    in use, once a frame, from the current and desired pixels.

    .. pydrake_system::

        name: HomographyEstimator
        input_ports:
        - pixels
        - valid
        - p_star
        - recorded
        - vanishing_points (only with num_directions > 0)
        - q_star (only with num_directions > 0)
        output_ports:
        - R_hat_d
        - alpha_1
        - normal
        - G
        - status
        - m1_hat
        - m1d_hat
        - features_in_use

    Matrices are 9-vectors, row-major. ``m1_hat`` and ``m1d_hat`` are ``A_hat^-1 p_1`` and
    ``A_hat^-1 p*_1`` (eqs. 11, 13) of the frame estimated, for the translation controller.
    ``status`` is a :data:`~tbz_drake.signals.STATUS` code; when it is not ``ok`` the other
    outputs hold their last good values (identity and 1 at the start). The math is
    :meth:`tbz_drake.control.estimator.TbzEstimator.estimate` with ``rotation``: a
    :class:`~tbz_drake.control.estimator.PlanarRotation` (the default) whose plane normal is held
    in this system's state, so every simulation starts afresh, or a
    :class:`~tbz_drake.control.estimator.VanishingPointRotation` (valid only in teach by showing)
    with ``num_directions > 0`` vanishing points.

    With more than 4 markers, hidden ones (``valid`` no) are dropped and the tick goes on with
    the visible ones while at least 4 are (:func:`~tbz_drake.control.visibility.select_visible`:
    a hidden point 1 is predicted from their homography;
    :func:`~tbz_drake.control.visibility.features_for_tick`); ``features_in_use`` is how many
    visible ones it used (0 when the tick did not run).
    """

    def __init__(self, *, num_markers, A_hat, rate_hz=30.0, offset=0.0, rotation=None,
                 num_directions=0):
        super().__init__()
        n = int(num_markers)
        self._estimator = TbzEstimator(A_hat=A_hat, rotation=rotation)
        check_directions(self._estimator.rotation, num_directions)
        self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
        self._valid_in = self.DeclareVectorInputPort("valid", n)
        self._p_star_in = self.DeclareVectorInputPort("p_star", 2 * n)
        self._recorded_in = self.DeclareVectorInputPort("recorded", 1)
        self._q_in = self._q_star_in = None
        if num_directions:
            self._q_in = self.DeclareVectorInputPort("vanishing_points", 3 * num_directions)
            self._q_star_in = self.DeclareVectorInputPort("q_star", 3 * num_directions)
        self._R = self.DeclareDiscreteState(np.eye(3).ravel())
        self._alpha = self.DeclareDiscreteState([1.0])
        self._normal = self.DeclareDiscreteState(self._estimator.n_prior)
        self._holding = self.DeclareDiscreteState([NO])  # YES once a normal is held
        self._G = self.DeclareDiscreteState(np.eye(3).ravel())
        self._status = self.DeclareDiscreteState([STATUS["waiting_for_desired_image"]])
        self._m1 = self.DeclareDiscreteState([0.0, 0.0, 1.0])
        self._m1d = self.DeclareDiscreteState([0.0, 0.0, 1.0])
        self._in_use = self.DeclareDiscreteState([0.0])
        for name, index in (("R_hat_d", self._R), ("alpha_1", self._alpha),
                            ("normal", self._normal), ("G", self._G), ("status", self._status),
                            ("m1_hat", self._m1), ("m1d_hat", self._m1d),
                            ("features_in_use", self._in_use)):
            self.DeclareStateOutputPort(name, index)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / positive_scalar(rate_hz, "rate_hz"),
                                                offset, self._update)

    def estimate(self, pixels, valid, p_star, recorded, q=None, q_star=None, n_held=None):
        """``(status, Estimate or None, features in use)`` for flattened inputs, with the plane
        normal held so far ``n_held`` (``None`` before the first):
        :meth:`~tbz_drake.control.estimator.TbzEstimator.estimate_frame`."""
        return self._estimator.estimate_frame(pixels, valid, p_star, recorded, q, q_star, n_held)

    def _update(self, context, discrete_state):
        q = q_star = None
        if self._q_in is not None:
            q, q_star = self._q_in.Eval(context), self._q_star_in.Eval(context)
        n_held = None
        if is_yes(context.get_discrete_state(self._holding).get_value()[0]):
            n_held = context.get_discrete_state(self._normal).get_value()
        status, diag, in_use = self.estimate(
            self._pixels_in.Eval(context), self._valid_in.Eval(context),
            self._p_star_in.Eval(context), self._recorded_in.Eval(context)[0], q, q_star,
            n_held)
        discrete_state.get_mutable_vector(self._status).SetFromVector([status])
        discrete_state.get_mutable_vector(self._in_use).SetFromVector(
            [in_use if status == STATUS["ok"] else 0.0])
        if status == STATUS["ok"]:
            discrete_state.get_mutable_vector(self._R).SetFromVector(diag.R_hat_d.ravel())
            discrete_state.get_mutable_vector(self._alpha).SetFromVector([diag.alpha_1])
            discrete_state.get_mutable_vector(self._normal).SetFromVector(diag.n)
            if np.all(np.isfinite(diag.n)):
                discrete_state.get_mutable_vector(self._holding).SetFromVector([YES])
            discrete_state.get_mutable_vector(self._G).SetFromVector(diag.G.ravel())
            discrete_state.get_mutable_vector(self._m1).SetFromVector(diag.m1)
            discrete_state.get_mutable_vector(self._m1d).SetFromVector(diag.m1d)
