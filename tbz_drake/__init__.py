"""tbz_drake: teach-by-zooming visual servo control (Mehta et al.) built on Drake.

The library:

* ``tbz_drake.vision`` and ``tbz_drake.control``: the math core, pure numpy;
* ``tbz_drake.systems``: the Drake LeafSystems that wrap it;
* ``tbz_drake.scenario`` (what a run is), ``tbz_drake.scene`` (the arm, the target and their
  geometry), ``tbz_drake.controllers`` (the controller socket) and ``tbz_drake.builder`` (the
  Diagram).

The application around it -- the ``tbz-drake`` command, runs, sweeps, figures, replays -- is
``tbz_drake.app``, which the library never imports.
"""

__version__ = "0.1.0"
