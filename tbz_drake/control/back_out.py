"""Backing out when a feature leaves the image (pure numpy).

With 4 features a hidden one stops the controller's tick: its twist is zero, the arm holds
still, and a feature that the motion carried out of the image never comes back. (A feature
hidden inside the image, behind something, comes back when that moves on: holding still is right
there. A feature counts as having left the image when its last seen pixel was within a border
band of the image's edge, :func:`left_the_image`.) Backing out remembers the twists the
controller commanded over its last frames and, when the controller reports ``features_lost``,
plays them back newest first and negated, one a frame: the arm retraces its recent path (to
first order: each twist is expressed in the flange frame of its own time) until the controller
sees every feature again, and then goes on under it. The memory is spent when the path is
retraced to its start; the arm then holds still, as it did before. At most ``max_recoveries``
times a run, so a goal whose path always leaves the view ends with a clear ``features_lost``
rather than a loop.

The memory, one vector that a system keeps in its Context: ``[mode, played, count, recoveries,
twists (frames x 6, oldest first)]``, where ``mode`` is :data:`PASS` or :data:`BACKING`,
``played`` how many twists the current backing has replayed, ``count`` how many of the rows hold
a twist of the current path.
"""

import numpy as np

from tbz_drake.signals import STATUS

#: The memory's modes: the controller's twist passed through, or the path played back.
PASS, BACKING = 0.0, 1.0
_HEAD = 4


def initial_memory(frames):
    """The memory at the start: passing through, nothing remembered."""
    return np.zeros(_HEAD + 6 * int(frames))


def is_backing(memory):
    """Whether the memory plays the path back this frame."""
    return memory[0] == BACKING


def command(memory, twist):
    """The twist ``[w_E, v_E]`` (6) to send this frame: the controller's ``twist``, or, while
    backing, the remembered twist due now, negated."""
    if memory[0] != BACKING:
        return twist
    frames = (len(memory) - _HEAD) // 6
    row = frames - 1 - int(memory[1])
    return -memory[_HEAD + 6 * row:_HEAD + 6 * row + 6]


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


def step(memory, twist, status, max_recoveries, left=True):
    """The memory after a frame in which the controller commanded ``twist`` (6) with ``status``
    (a :data:`~tbz_drake.signals.STATUS` code).

    Passing through, an ``ok`` frame's twist is remembered (the oldest forgotten), and a
    ``features_lost`` frame starts backing out, if a feature ``left`` through the image's
    edge (:func:`left_the_image`), there is a path to retrace and recoveries are left.
    Backing, a frame with every feature seen again (any status but ``features_lost``) ends
    it and forgets the path (the controller takes the arm on from there); otherwise the next
    older twist is due, and when none is left the arm holds still."""
    out = np.array(memory, dtype=float)
    frames = (len(out) - _HEAD) // 6
    lost = status == STATUS["features_lost"]
    if out[0] == BACKING:
        out[1] += 1.0
        if not lost or out[1] >= out[2]:
            out[0], out[1], out[2] = PASS, 0.0, 0.0
        return out
    if lost:
        if left and out[2] > 0 and out[3] < max_recoveries:
            out[0], out[1] = BACKING, 0.0
            out[3] += 1.0
        return out
    if status == STATUS["ok"] and frames > 0:
        out[_HEAD:-6] = out[_HEAD + 6:]
        out[-6:] = twist
        out[2] = min(out[2] + 1.0, frames)
    return out
