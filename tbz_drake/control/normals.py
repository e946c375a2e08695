"""Which plane normal the planar rotation estimate holds (pure numpy; docs/design.md section
2.4): the prior, the first frame's decomposition, or a decomposition again whenever the held one
stops explaining the homography."""

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tbz_drake.vision.decomposition import (
    decompose_homography,
    normal_constrained_rotation,
    select_decomposition,
)


def _decomposed(H_n, m_d, n_held, n_prior):
    """The normal of the decomposition of ``H_n`` that keeps every point in front, nearest the
    normal held so far (or the prior before the first); with no such solution the normal held
    so far, or ``ValueError`` when there is none."""
    solutions = decompose_homography(H_n)
    prior = n_prior if n_held is None else n_held
    try:
        return select_decomposition(solutions, m_d, prior).n
    except ValueError:
        # No solution keeps every point in front (a wrong calibration can do this on a tilted
        # plane): keep the normal held so far; with none, the tick is degenerate.
        if n_held is None:
            raise
    return np.asarray(n_held, dtype=float)


@dataclass
class PriorNormal:
    """Hold the prior normal ``[0, 0, 1]`` in the desired frame, the target roughly facing the
    desired view (the default; 40/40 in the sweep of docs/design.md section 4.2)."""

    #: Whether the normal is held from tick to tick (this one never changes).
    holds: ClassVar[bool] = False

    def check(self, name):
        """Nothing to check."""

    def held_normal(self, H_n, m_d, n_held, n_prior):
        """The normal a tick uses: the prior ``n_prior``."""
        return n_prior


@dataclass
class FirstNormal:
    """Hold the normal of the first frame's homography decomposition."""

    holds: ClassVar[bool] = True

    def check(self, name):
        """Nothing to check."""

    def held_normal(self, H_n, m_d, n_held, n_prior):
        """``n_held``, or the decomposition of ``H_n`` before the first (``n_held`` None).
        Raises ``ValueError`` when it must decompose and no solution keeps every point in
        front of the camera."""
        if n_held is None:
            return _decomposed(H_n, m_d, n_held, n_prior)
        return np.asarray(n_held, dtype=float)


@dataclass
class ReestimatedNormal:
    """Decompose again whenever ``|x_h . n|`` exceeds ``threshold``, with ``x_h`` the part of
    the homography that the held normal's rotation does not explain."""

    threshold: float = 0.02
    """``|x_h . n|`` above which the homography is decomposed again."""

    holds: ClassVar[bool] = True

    def check(self, name):
        """Raise ``ValueError`` for a threshold that is not a positive finite number."""
        if not (math.isfinite(self.threshold) and self.threshold > 0.0):
            raise ValueError(f"{name}.threshold: must be a positive finite number, got "
                             f"{self.threshold}")

    def held_normal(self, H_n, m_d, n_held, n_prior):
        """``n_held``, decomposed anew before the first and whenever ``|x_h . n|`` exceeds the
        threshold. Raises ``ValueError`` as :meth:`FirstNormal.held_normal`."""
        need = n_held is None
        if not need:
            x_h = H_n - normal_constrained_rotation(H_n, n_held)
            need = np.linalg.norm(x_h @ n_held) > self.threshold
        if need:
            return _decomposed(H_n, m_d, n_held, n_prior)
        return np.asarray(n_held, dtype=float)


#: Which plane normal the planar rotation estimate holds: ``!PriorNormal {}``,
#: ``!FirstNormal {}`` or ``!ReestimatedNormal {threshold}``.
NormalPolicy = PriorNormal | FirstNormal | ReestimatedNormal
