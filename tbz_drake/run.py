"""Simulate a Scenario's diagram and collect the ``results.json`` contract."""

import time

import numpy as np
from pydrake.systems.analysis import Simulator

from tbz_drake.builder import FLANGE, body_poses_at, build_diagram
from tbz_drake.control import beta0
from tbz_drake.systems import STATUS
from tbz_drake.vision.camera import project_points
from tbz_drake.vision.realizability import best_camera_pose

#: A run with ideal cameras has converged when |e_w| and |e_v| end below these (they reach
#: ~1e-10 without noise).
CONVERGED_E_W = 1e-4
CONVERGED_E_V = 1e-4
#: With rendered cameras the estimated errors are noise-limited (pixelisation, ~0.04 px): they
#: settle at 1e-3 - 5e-3 rad and ~5e-4 while the pose stays within about a millimetre.
CONVERGED_RENDERED_E_W = 1e-2
CONVERGED_RENDERED_E_V = 2e-3


def convergence_thresholds(scenario):
    """``(e_w, e_v)`` bounds for ``final.converged``: the scenario's, or the defaults above."""
    rendered = scenario.camera == "rendered"
    e_w = scenario.converged_e_w
    e_v = scenario.converged_e_v
    if e_w is None:
        e_w = CONVERGED_RENDERED_E_W if rendered else CONVERGED_E_W
    if e_v is None:
        e_v = CONVERGED_RENDERED_E_V if rendered else CONVERGED_E_V
    return e_w, e_v


def marker_positions(scenario):
    """``p_WM`` (N, 3) of the target's markers."""
    X_WT = scenario.X_WT.matrix()
    return np.asarray(scenario.markers_T) @ X_WT[:3, :3].T + X_WT[:3, 3]


def camera_pose(plant, arm, q, X_EC):
    """``X_WC`` (4x4) of the on-board camera with the arm at ``q``."""
    flange = plant.GetBodyByName(FLANGE, arm).index()
    return body_poses_at(plant, q)[flange].GetAsMatrix4() @ X_EC


def truth(scenario, plant, arm):
    """The ground truth of a run, computed at teach time (``results.json`` key ``truth``)."""
    s = scenario
    A, A_hat, X_EC, X_EC_hat = s.A.matrix(), s.A_hat.matrix(), s.X_EC.matrix(), s.X_EC_hat.matrix()
    p_WM = marker_positions(s)
    X_WC0 = camera_pose(plant, arm, s.q0, X_EC)
    out = {
        "A": A, "A_hat": A_hat, "A_f": s.A_f.matrix(), "A_star": s.A_star.matrix(),
        "X_EC": X_EC, "X_EC_hat": X_EC_hat, "X_WF": s.X_WF.matrix(), "p_W_markers": p_WM,
        "X_WC_initial": X_WC0, "Z1_star_hat": s.Z1_star_hat, "gains": s.gains.as_dict(),
        "beta0": beta0(A, A_hat, X_EC[:3, :3], X_EC_hat[:3, :3]),
    }
    if s.mode == "tbs":
        X_teach = camera_pose(plant, arm, s.q_teach, X_EC)
        out["X_WC_teach"] = X_teach
        p_star = project_points(p_WM, X_teach, A)[0]
        guess = X_teach
    else:
        p_star = project_points(p_WM, s.X_WF.matrix(), s.A_star.matrix())[0]
        guess = X_WC0
    _, out["realizability_residual_px"] = best_camera_pose(p_WM, A, p_star, guess)
    return out


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (np.ndarray, list, tuple)):
        return np.asarray(value, dtype=float).tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def run(*, scenario, meshcat=None, monitor=None):
    """Build and simulate ``scenario``; return the ``results.json`` dictionary.

    Keys: ``t``, ``e_w``, ``e_v``, ``e_p`` (pixel error of point 1), ``w_E``, ``v_E``, ``q``,
    ``qdot`` (time series), ``final`` (``X_WC``, ``pixel_error`` per marker, ``e_w``, ``e_v``,
    ``converged``, ``status``), ``truth`` (see :func:`truth`) and ``wall_time_s``.
    ``monitor(context)`` is called every simulator step, e.g. for a progress bar.
    """
    built = build_diagram(scenario, meshcat=meshcat)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    plant_context = built.plant.GetMyContextFromRoot(context)
    built.plant.SetPositions(plant_context, built.arm, scenario.q0)
    if monitor is not None:
        simulator.set_monitor(monitor)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(scenario.duration)
    wall = time.perf_counter() - start

    t, series = built.logs(context)
    nq = built.plant.num_positions(built.arm)
    pixels, p_star = series["pixels"], series["p_star"]
    e_p = pixels[:, :2] - p_star[:, :2]
    q_final = built.plant.GetPositions(plant_context, built.arm)
    X_WC = camera_pose(built.plant, built.arm, q_final, scenario.X_EC.matrix())
    final_pixels = project_points(marker_positions(scenario), X_WC, scenario.A.matrix())[0]
    pixel_error = np.linalg.norm(final_pixels - p_star[-1].reshape(-1, 2), axis=1)
    e_w, e_v = series["e_w"][-1], series["e_v"][-1]
    status_code = series["status"][-1][0]
    bound_w, bound_v = convergence_thresholds(scenario)
    converged = bool(status_code == 0.0 and np.linalg.norm(e_w) < bound_w
                     and np.linalg.norm(e_v) < bound_v)
    status = next(name for name, code in STATUS.items() if code == status_code)
    results = {
        "t": t, "e_w": series["e_w"], "e_v": series["e_v"], "e_p": e_p,
        "w_E": series["w_E"], "v_E": series["v_E"], "q": series["state"][:, :nq],
        "qdot": series["state"][:, nq:],
        "final": {"X_WC": X_WC, "pixel_error": pixel_error, "e_w": e_w, "e_v": e_v,
                  "converged": converged, "status": status},
        "truth": truth(scenario, built.plant, built.arm),
        "wall_time_s": wall,
    }
    return _jsonable(results)
