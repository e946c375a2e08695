"""Monte-Carlo sweeps: many runs of a scenario under random calibration errors and starts, for
several controllers, on local processes or a Dask cluster.

    tbz-drake sweep SCENARIO.yaml --runs N --controllers tbz,ibvs,pbvs --workers K --out DIR
                    [--executor dask://HOST:PORT]

Three parts: :mod:`~tbz_drake.app.sweep.sampling` draws the trials,
:mod:`~tbz_drake.app.sweep.execution` runs them, :mod:`~tbz_drake.app.sweep.summary` tabulates
and plots them.

Each trial draws, from a generator seeded by ``(seed, trial)``:

* the estimate ``A_hat``: each focal term off by up to ``focal`` (relative), the principal
  point by up to ``principal`` px, the skew angle by up to ``skew`` rad;
* the estimate ``R_EC_hat``: the true ``R_EC`` turned by up to ``rotation`` deg about a random
  axis;
* the start ``arm.q0``: each joint of the scenario's moved by up to ``start`` rad, redrawn
  until the target is in view;
* with ``tilt`` > 0, the target plate tilted by up to ``tilt`` deg about a random horizontal
  axis and turned about the vertical (redrawn until both cameras see it);
* with ``depth`` > 0, the guess ``Z1_star_hat``: the true depth of point 1 at the goal times a
  factor from ``1 - depth`` to ``1 + depth``.

Each trial's goal -- the teach pose, or in teach by zooming the pose that best reproduces the
zoomed image -- is checked with Drake's ``InverseKinematics`` from the start; a trial whose goal
the arm cannot reach is marked ``reachable = False`` and counted apart, not as a controller
failure. The controller names are the controller types' variants
(:func:`tbz_drake.controllers.controller_variants`): ``tbz``, ``tbz_model`` (``refine:
!ImageRefine {jacobian: !ModelJacobian {}}``), ``tbz_paper`` (``refine: !NoRefine {}``),
``tbz_adaptive``, ``tbz_paper_adaptive`` (``depth: !AdaptiveDepth {}``), ``ibvs``,
``ibvs_layout``, ``pbvs``, ``hbvs``. Each is merged over the scenario's controller, so the rest
of a controller of the same type is kept.

Every controller runs on the same trials. The scenario is resolved once (file and
``--scenario_text``, the same deep merge as ``tbz-drake run``) and sent to the workers as YAML;
each trial's draws are merged over it the same way. Workers build their own diagrams (Diagrams
do not pickle), in ``spawn``-started processes (a forked worker hangs once its parent has
rendered, docs/design.md section 9.7). A run that raises, exceeds its wall-clock limit, or
kills its worker process is recorded as failed with its reason, and the sweep goes on.
"""
