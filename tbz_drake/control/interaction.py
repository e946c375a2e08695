"""The interaction matrix of image points (pure numpy), shared by IBVS and the precision
stage, and the choice of where it is evaluated."""

from dataclasses import dataclass

import numpy as np

from tbz_drake._checks import finite_array


def point_interaction_matrix(m, Z):
    """Stacked ``(2N, 6)`` interaction matrix of normalised points ``m`` (N, 2 or 3) at depths
    ``Z`` (N,) [m]: ``d[x, y]/dt = L [v_C; w_C]`` (Chaumette and Hutchinson 2006, eq. 11)."""
    m = finite_array(m, "m")
    Z = finite_array(Z, "Z", shape=(len(m),))
    if np.any(Z <= 0.0):
        raise ValueError("depths Z must be positive")
    return interaction_blocks(m[:, 0], m[:, 1], 1.0 / Z).reshape(-1, 6)


def interaction_blocks(x, y, rho):
    """``(N, 2, 6)`` interaction matrices of normalised points ``(x, y)`` at inverse depths
    ``rho``, unchecked (the hot path of :func:`point_interaction_matrix`)."""
    L = np.zeros((len(x), 2, 6))
    L[:, 0, 0] = L[:, 1, 1] = -rho
    L[:, 0, 2], L[:, 1, 2] = x * rho, y * rho
    L[:, 0, 3], L[:, 0, 4], L[:, 0, 5] = x * y, -(1.0 + x * x), y
    L[:, 1, 3], L[:, 1, 4], L[:, 1, 5] = 1.0 + y * y, -x * y, -x
    return L


@dataclass
class AtMean:
    """The interaction matrix evaluated at both images and averaged (the default): ``L =
    (L(current) + L(desired)) / 2``, which follows a straight line in the image best
    (Chaumette and Hutchinson 2006, section IV.A)."""

    def choose(self, current, desired):
        """The matrix from the two thunks that compute it at the current and the desired
        image."""
        return 0.5 * (current() + desired())


@dataclass
class AtCurrent:
    """The interaction matrix at the current image and depths, ``L = L(current)``."""

    def choose(self, current, desired):
        return current()


@dataclass
class AtDesired:
    """The interaction matrix at the desired image and depths, ``L = L(desired)``: constant
    over a run."""

    def choose(self, current, desired):
        return desired()


#: Where an interaction matrix is evaluated: ``!AtMean {}``, ``!AtCurrent {}`` or
#: ``!AtDesired {}``.
Interaction = AtMean | AtCurrent | AtDesired


def check_interaction(value, name):
    """``value`` when it is one of :data:`Interaction`'s types; ``ValueError`` naming ``name``
    otherwise."""
    if not isinstance(value, (AtMean, AtCurrent, AtDesired)):
        raise ValueError(f"{name}: must be !AtMean {{}}, !AtCurrent {{}} or !AtDesired {{}}, got "
                         f"{value!r}")
    return value
