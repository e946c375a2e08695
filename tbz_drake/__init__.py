"""tbz_drake: teach-by-zooming visual servo control (Mehta et al.) built on Drake.

The math core (``tbz_drake.vision``, ``tbz_drake.control``) is pure numpy; the Drake systems
wrap it.
"""

__version__ = "0.1.0"
