"""The application around the library: the ``tbz-drake`` command (:mod:`~tbz_drake.app.cli`,
which writes a run's ``results.json`` from :func:`tbz_drake.simulation.simulate`), sweeps, the
paper's reproduction, the demo, and the outputs (figures, pictures, replays, progress displays,
the feature-accuracy tool).

The library (``tbz_drake.vision``, ``tbz_drake.control``, ``tbz_drake.systems``,
``tbz_drake.scenario``, ``tbz_drake.scene``, ``tbz_drake.controllers``, ``tbz_drake.arms``,
``tbz_drake.builder``, ``tbz_drake.simulation``, ``tbz_drake.evaluation``) never imports this
package.
"""
