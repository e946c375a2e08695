"""The application around the library: the ``tbz-drake`` command (:mod:`~tbz_drake.app.cli`),
runs and their ``results.json`` (:mod:`~tbz_drake.app.run`), sweeps, the paper's reproduction,
the demo, and the outputs (figures, pictures, replays, progress displays, the feature-accuracy
tool).

The library (``tbz_drake.vision``, ``tbz_drake.control``, ``tbz_drake.systems``,
``tbz_drake.scenario``, ``tbz_drake.scene``, ``tbz_drake.controllers``, ``tbz_drake.builder``)
never imports this package.
"""
