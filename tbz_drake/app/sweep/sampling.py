"""The trials of a sweep: what each draws (the package docstring), and the tasks that run every
controller on every trial."""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix

from tbz_drake.controllers import controller_variants
from tbz_drake.geometry import rotation_from_axis_angle
from tbz_drake.scenario import dump_scenario, load_scenario, merge_scenario
from tbz_drake.scene import check_geometry, desired_depth, goal_reachable, tilted_target
from tbz_drake.schema import flow


@dataclass
class SweepConfig:
    """The distribution of a sweep (the package docstring)."""

    runs: int = 20
    controllers: tuple = ("tbz", "ibvs", "pbvs")
    """Names of :func:`~tbz_drake.controllers.controller_variants`."""
    focal: float = 0.2
    principal: float = 20.0
    skew: float = 0.02
    rotation: float = 5.0
    start: float = 0.1
    seed: int = 0
    tilt: float = 0.0
    """Tilt the target plate by up to this [deg] about a random horizontal axis."""
    depth: float = 0.0
    """Draw ``Z1_star_hat`` off the true depth by a factor from ``1 - depth`` to
    ``1 + depth``; 0 keeps the scenario's."""
    duration: float = None
    """Overrides the scenario's duration when set [s]."""
    timeout_s: float = 300.0
    """Wall-clock limit of one run."""


def _rpy_deg(R):
    return [float(x) for x in np.degrees(RollPitchYaw(RotationMatrix(R)).vector())]


def sample_trial(scenario, config, trial):
    """The overrides of trial ``trial``: data to merge over ``scenario``
    (:func:`~tbz_drake.scenario.merge_scenario`)."""
    rng = np.random.default_rng([config.seed, trial])
    A = scenario.A
    overrides = {
        "A_hat": {"l1": A.l1 * (1 + rng.uniform(-config.focal, config.focal)),
                  "l2": A.l2 * (1 + rng.uniform(-config.focal, config.focal)),
                  "u0": A.u0 + rng.uniform(-config.principal, config.principal),
                  "v0": A.v0 + rng.uniform(-config.principal, config.principal),
                  "phi": A.phi + rng.uniform(-config.skew, config.skew)},
    }
    axis = rng.normal(size=3)
    turn = rotation_from_axis_angle(axis / np.linalg.norm(axis),
                                    np.radians(rng.uniform(0.0, config.rotation)))
    overrides["X_EC_hat"] = {"xyz": list(scenario.X_EC.xyz),
                             "rpy_deg": _rpy_deg(scenario.X_EC.matrix()[:3, :3] @ turn)}
    for _ in range(100):
        q0 = scenario.arm.draw_start(rng, config.start)
        if config.tilt > 0:
            X_WT = tilted_target(scenario, rng.uniform(0.0, config.tilt),
                                 rng.uniform(0.0, 360.0), rng.uniform(-180.0, 180.0))
            overrides["X_WT"] = {"xyz": X_WT.xyz, "rpy_deg": X_WT.rpy_deg}
        candidate = merge_scenario(scenario, {**overrides, "arm": {"q0": q0}}, "the trial")
        try:
            check_geometry(candidate)
        except ValueError:
            continue
        overrides["arm"] = {"q0": q0}
        if config.depth > 0:
            truth = desired_depth(merge_scenario(scenario, overrides, "the trial"))
            overrides["Z1_star_hat"] = truth * (1.0 + rng.uniform(-config.depth, config.depth))
        return overrides
    raise ValueError(f"trial {trial}: no start within +-{config.start} rad sees the target")


def trial_goal_reachable(scenario):
    """Whether the arm can reach ``scenario``'s goal from its start: the teach pose (where the
    arm was), or the least-squares pose for the zoomed image."""
    goal = scenario.teacher.ground_truth(scenario)
    if goal.X_WC_teach is not None:
        return True  # the arm was there
    return goal_reachable(scenario, goal.X_WC_goal)[0]


def make_tasks(scenario, config, faults=None):
    """The tasks of a sweep of ``scenario`` (a resolved :class:`~tbz_drake.scenario.Scenario`,
    or YAML text of one): every controller on every trial. Each task is a dict of plain data
    (``scenario_yaml``, ``overrides_yaml``, ``controller``, ``trial``, ``duration``,
    ``timeout_s``, ``reachable``, and ``fault`` from ``faults`` ``{(controller, trial): kind}``
    to exercise the harness)."""
    if isinstance(scenario, str):
        scenario = load_scenario(text=scenario)
    variants = controller_variants()
    unknown = [c for c in config.controllers if c not in variants]
    if unknown:
        raise ValueError(f"unknown controller {unknown[0]!r}; choose from "
                         f"{', '.join(variants)}")
    text = dump_scenario(scenario)
    tasks = []
    for trial in range(config.runs):
        overrides = sample_trial(scenario, config, trial)
        reachable = trial_goal_reachable(merge_scenario(scenario, overrides, "the trial"))
        for controller in config.controllers:
            task = {"scenario_yaml": text, "overrides_yaml": flow(overrides),
                    "controller": controller, "trial": trial, "duration": config.duration,
                    "timeout_s": config.timeout_s, "reachable": reachable}
            if faults and (controller, trial) in faults:
                task["fault"] = faults[(controller, trial)]
            tasks.append(task)
    return tasks
