"""Backing out when a feature leaves the image (pure numpy).

With 4 features a hidden one stops the controller's tick: its twist is zero, the arm holds
still, and a feature that the motion carried out of the image never comes back. (A feature
hidden inside the image, behind something, comes back when that moves on: holding still is
right there. A feature counts as having left the image when its last seen pixel was within a
border band of the image's edge, :func:`left_the_image`.)

Backing out remembers the flange's measured poses over the last frames in which the controller
saw every feature and, when the controller reports ``features_lost``, leads the flange back
through them, newest first, until the controller sees every feature again; the controller
then takes the arm on from there. It follows the poses the arm reached, not the twists it was
given, so a motion that a joint limit bent is retraced as it happened. The memory is spent
when the path is retraced to its start; the arm then holds still, as before. At most
``max_recoveries`` times a run, so a goal whose path always leaves the view ends with a clear
``features_lost`` rather than a loop.

The memory, one vector that a system keeps in its Context: ``[mode, played, count,
recoveries, poses (frames x 12: R_WE row-major, then p_WE; oldest first)]``, where ``mode`` is
:data:`PASS` or :data:`BACKING`, ``played`` how far back along the path the current backing
has gone [frames], ``count`` how many rows hold a pose of the current path.
"""

import math

import numpy as np

from tbz_drake.control.rotation import rotation_error
from tbz_drake.signals import STATUS

#: The memory's modes: the controller's twist passed through, or the path retraced.
PASS, BACKING = 0.0, 1.0
_HEAD = 4
_POSE = 12


def initial_memory(frames):
    """The memory at the start: passing through, nothing remembered."""
    return np.zeros(_HEAD + _POSE * int(frames))


def is_backing(memory):
    """Whether the memory leads the flange back this frame."""
    return memory[0] == BACKING


def left_the_image(p_last, seen_last, seen, width, height, border):
    """Whether a feature seen in the last frame at ``p_last`` (N, 2) [px] and not seen now
    was within ``border`` [px] of the image's edge there: it has left through the edge (a
    feature hidden further inside is behind something). ``seen_last`` and ``seen`` are the
    frames' yes/no flags (N,)."""
    gone = (np.asarray(seen_last) > 0.5) & ~(np.asarray(seen) > 0.5)
    if not gone.any():
        return False
    u, v = np.asarray(p_last, float)[gone].T
    near = (u < border) | (v < border) | (u > width - border) | (v > height - border)
    return bool(near.any())


def target_pose(memory):
    """``(R_WE, p_WE)`` of the remembered pose that the backing leads to now."""
    frames = (len(memory) - _HEAD) // _POSE
    row = frames - 1 - min(int(memory[1]), int(memory[2]) - 1)
    pose = memory[_HEAD + _POSE * row:_HEAD + _POSE * (row + 1)]
    return pose[:9].reshape(3, 3), pose[9:]


def command(memory, twist, X_WE, period, speed):
    """The twist ``[w_E, v_E]`` (6) to send this frame: the controller's ``twist``, or, while
    backing, the one that takes the flange from its measured pose ``X_WE`` (4, 4) to the
    remembered pose due now in ``period / speed`` [s] (in E: the angle-axis of ``R_WE^T R``,
    and ``R_WE^T (p - p_WE)``)."""
    if memory[0] != BACKING:
        return twist
    R, p = target_pose(memory)
    X_WE = np.asarray(X_WE, float)
    R_EW = X_WE[:3, :3].T
    rate = speed / period
    return np.concatenate([rate * rotation_error(R_EW.dot(R)),
                           rate * R_EW.dot(p - X_WE[:3, 3])])


def step(memory, X_WE, status, max_recoveries, left=True, speed=0.5):
    """The memory after a frame with the flange at ``X_WE`` (4, 4) and the controller's
    ``status`` (a :data:`~tbz_drake.signals.STATUS` code).

    Passing through, an ``ok`` frame's pose is remembered (the oldest forgotten), and a
    ``features_lost`` frame starts backing out, if a feature ``left`` through the image's edge
    (:func:`left_the_image`), there is a path to retrace and recoveries are left. Backing, a
    frame with every feature seen again (any status but ``features_lost``) ends it and
    forgets the path (the controller takes the arm on from there); otherwise the target moves
    ``speed`` poses further back, and when none is left the arm holds still."""
    out = np.array(memory, dtype=float)
    frames = (len(out) - _HEAD) // _POSE
    lost = status == STATUS["features_lost"]
    if out[0] == BACKING:
        out[1] += speed
        if not lost or math.floor(out[1]) >= out[2]:
            out[0], out[1], out[2] = PASS, 0.0, 0.0
        return out
    if lost:
        if left and out[2] > 0 and out[3] < max_recoveries:
            out[0], out[1] = BACKING, 0.0
            out[3] += 1.0
        return out
    if status == STATUS["ok"] and frames > 0:
        X_WE = np.asarray(X_WE, float)
        out[_HEAD:-_POSE] = out[_HEAD + _POSE:]
        out[-_POSE:-3] = X_WE[:3, :3].ravel()
        out[-3:] = X_WE[:3, 3]
        out[2] = min(out[2] + 1.0, frames)
    return out
