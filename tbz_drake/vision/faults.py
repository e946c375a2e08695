"""Feature faults an ideal camera can inject (pure numpy): what each does to a frame's pixels
and visibility flags."""

from dataclasses import dataclass


@dataclass
class Hidden:
    """The marker reported as not visible: an occlusion, or the marker leaving the view."""

    def apply(self, pixels, valid, k):
        """Mark feature ``k`` of ``valid`` (N) not visible, in place."""
        valid[k] = 0.0


@dataclass
class Collinear:
    """The marker reported at the midpoint of the next two, so that three image points are
    collinear and no homography is defined."""

    def apply(self, pixels, valid, k):
        """Move feature ``k`` of ``pixels`` (N, 2) to the midpoint of features ``k + 1`` and
        ``k + 2`` (cyclically), in place."""
        n = len(pixels)
        pixels[k] = 0.5 * (pixels[(k + 1) % n] + pixels[(k + 2) % n])


#: What a fault does: ``!Hidden {}`` or ``!Collinear {}``.
FaultKind = Hidden | Collinear
#: The kinds, for checks of Python callers' input.
FAULT_KINDS = (Hidden, Collinear)


def check_fault_kind(kind, name):
    """``kind`` when it is one of :data:`FAULT_KINDS`; ``ValueError`` naming ``name``
    otherwise."""
    if not isinstance(kind, FAULT_KINDS):
        raise ValueError(f"{name}: must be !Hidden {{}} or !Collinear {{}}, got {kind!r}")
    return kind
