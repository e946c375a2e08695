"""The features a tick can use when some are hidden (occlusion, the image border).

With more than 4 features, a tick goes on with the visible ones as long as at least 4 are
visible. Point 1 drives the translation error (the paper's footnote 2), so when it is hidden its
current pixel is predicted from the homography of the visible ones, ``p_1 ~ G p*_1`` (eq. 18),
which is exact for the plane the features lie on (docs/design.md section 13).
"""

import numpy as np

from tbz_drake.signals import all_yes, yes_flags
from tbz_drake.vision.homography import estimate_homography, fast_homography

#: Fewest visible features a tick uses (a homography needs 4).
MIN_VISIBLE = 4


def select_visible(p, p_star, valid):
    """``(rows, p_use, p_star_use)`` for current and desired pixels ``p``, ``p_star`` (N, 2) and
    visibility flags ``valid`` (N,), or None when fewer than :data:`MIN_VISIBLE` are visible.

    ``rows`` are the indices of the features used, point 1 (index 0) always first: all of them
    when all are visible; otherwise the visible ones, with point 1 predicted from their
    homography when it is hidden. Raises ``ValueError`` (from
    :func:`~tbz_drake.vision.homography.estimate_homography`) when point 1 is hidden and the
    visible ones do not fix a homography.
    """
    visible = np.flatnonzero(yes_flags(valid))
    if len(visible) == len(p):
        return visible, p, p_star
    if len(visible) < MIN_VISIBLE:
        return None
    if visible[0] == 0:
        return visible, p[visible], p_star[visible]
    # The tick's own fast path where it applies (5 or more visible), else the general one.
    G = fast_homography(p_star[visible], p[visible])
    if G is None:
        G = estimate_homography(p_star[visible], p[visible])
    q = G @ np.array([p_star[0, 0], p_star[0, 1], 1.0])
    if not q[2] > 0.0 and not q[2] < 0.0:
        raise ValueError("point 1's predicted pixel is at infinity")
    rows = np.concatenate([[0], visible])
    return rows, np.vstack([q[:2] / q[2], p[visible]]), p_star[rows]


def features_for_tick(p, p_star, valid):
    """What a tick runs on: ``(rows, p_use, p_star_use)`` as :func:`select_visible` gives them,
    or the status that stops it, ``"features_lost"`` or ``"degenerate"``.

    With exactly 4 features there is nothing to drop: a hidden one stops the tick. With more,
    the visible ones are used (:func:`select_visible`)."""
    if len(p) <= MIN_VISIBLE:
        if all_yes(valid):
            return np.arange(len(p)), p, p_star
        return "features_lost"
    try:
        use = select_visible(p, p_star, valid)
    except ValueError:
        return "degenerate"
    return "features_lost" if use is None else use
