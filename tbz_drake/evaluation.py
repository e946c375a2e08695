"""How a run is judged: its ground truth at teach time, what its recorded desired image allows
(the teach floor), its verdict over the last second, and why it ended where it did
(docs/design.md section 10.4). :func:`tbz_drake.simulation.simulate` calls these on every run;
they need only the scenario and the run's logged series.
"""

import numpy as np

from tbz_drake.control import beta0
from tbz_drake.control.refine import STAGES
from tbz_drake.scene import marker_positions, onboard_camera_pose, teach_floor
from tbz_drake.signals import STATUS
from tbz_drake.vision.camera import project_points
from tbz_drake.vision.realizability import predicted_teach_floor

#: The verdict looks at the last this many seconds of the run, not its last sample.
VERDICT_WINDOW = 1.0
#: With pixel noise, a settled run's image error against the recorded desired image stays
#: within this factor of what the noise explains, ``sqrt(fit^2 + 2 sigma^2)`` (``fit`` the best
#: pose's error against the recorded image; the current image adds ``sigma`` per coordinate,
#: and so does the pose's jitter about its equilibrium).
NOISE_BAND = 1.5
#: ... and its twist, averaged over the window, stays below this times ``sigma`` [rad/s and
#: m/s per px]: the noise-driven jitter of a settled loop averages out to less.
NOISY_SETTLED_PER_PX = 0.05


def verdict(scenario, t, series, truths=None, limits=None):
    """``(converged, detail)`` over the last :data:`VERDICT_WINDOW` seconds (docs/design.md
    section 10.4), for every controller, so that the noise of one sample cannot flip it.

    The status must be ``ok`` throughout the window. Then:

    * the paper's laws alone (a controller whose ``verdict_by_errors``, such as
      ``!Tbz {refine: !NoRefine {}}``): the means of ``|e_w|`` and ``|e_v|`` over the window
      are below the scenario's ``convergence_thresholds()``;
    * every other controller: the twist, averaged over the window, is below the scenario's
      ``settled_bound()`` -- it has died out, so the law's own equilibrium (for the precision
      stage, the least image error over all the features) is reached; the precision stage must
      also be in its image stage throughout.

    With pixel noise of known size ``sigma`` (an ideal camera's ``noise_px``; ``truths`` with
    ``teach_fit_px`` and the arm's joint ``limits`` given) every controller is judged the
    same way instead, by what its noise explains: no joint at a limit; its image error against
    the recorded desired image, averaged over the window, within :data:`NOISE_BAND` of
    ``sqrt(fit^2 + 2 sigma^2)``; its mean twist under :data:`NOISY_SETTLED_PER_PX` times
    ``sigma`` (unless ``converged_twist`` sets the bound); the precision stage in its image
    stage. A loop still on its way, or stuck at a limit, reads not converged.
    """
    t = np.asarray(t)
    window = t >= t[-1] - VERDICT_WINDOW - 1e-9
    if not np.all(series["status"][window, 0] == STATUS["ok"]):
        return False, "status not ok throughout the last second"
    sigma = scenario.camera.pixel_noise_px() or 0.0
    if sigma > 0.0 and truths is not None and "teach_fit_px" in truths and limits is not None:
        return _noisy_verdict(scenario, series, window, truths, limits, sigma)
    if scenario.controller.verdict_by_errors:
        bound_w, bound_v = scenario.convergence_thresholds()
        e_w = float(np.linalg.norm(series["e_w"][window], axis=1).mean())
        e_v = float(np.linalg.norm(series["e_v"][window], axis=1).mean())
        return e_w < bound_w and e_v < bound_v, f"mean |e_w| {e_w:.2e}, mean |e_v| {e_v:.2e}"
    if "stage" in series and not np.all(series["stage"][window, 0] == STAGES.index("image")):
        return False, "the precision stage is not in its image stage"
    bound = scenario.settled_bound()
    w = float(np.linalg.norm(series["w_E"][window].mean(axis=0)))
    v = float(np.linalg.norm(series["v_E"][window].mean(axis=0)))
    return w < bound and v < bound, f"mean twist |w_E| {w:.2e} rad/s, |v_E| {v:.2e} m/s"


def _noisy_verdict(scenario, series, window, truths, limits, sigma):
    """The verdict of a run with pixel noise ``sigma`` (:func:`verdict`)."""
    lower, upper = limits
    q = series["state"][-1, :len(lower)]
    at_limit = np.flatnonzero((q <= lower + AT_LIMIT) | (q >= upper - AT_LIMIT))
    if at_limit.size:
        return False, f"joint {', '.join(str(k + 1) for k in at_limit)} at its limit"
    if "stage" in series and not np.all(series["stage"][window, 0] == STAGES.index("image")):
        return False, "the precision stage is not in its image stage"
    e = (series["pixels"][window] - series["p_star"][window]).reshape(window.sum(), -1, 2)
    measured = float(np.sqrt(np.mean(np.sum(e * e, axis=2), axis=1)).mean())
    band = NOISE_BAND * float(np.sqrt(truths["teach_fit_px"] ** 2 + 2.0 * sigma ** 2))
    bound = (scenario.converged_twist if scenario.converged_twist is not None
             else NOISY_SETTLED_PER_PX * sigma)
    w = float(np.linalg.norm(series["w_E"][window].mean(axis=0)))
    v = float(np.linalg.norm(series["v_E"][window].mean(axis=0)))
    detail = (f"image error {measured:.2f} px against the recorded image (noise explains "
              f"{band:.2f}), mean twist |w_E| {w:.2e} rad/s, |v_E| {v:.2e} m/s")
    return measured <= band and w < bound and v < bound, detail


def truth(scenario):
    """The ground truth of a run, computed at teach time (``results.json`` key ``truth``)."""
    s = scenario
    A, A_hat, X_EC, X_EC_hat = s.A.matrix(), s.A_hat.matrix(), s.X_EC.matrix(), s.X_EC_hat.matrix()
    p_WM = marker_positions(s)
    goal = s.teacher.ground_truth(s)
    out = {
        "A": A, "A_hat": A_hat, "X_EC": X_EC, "X_EC_hat": X_EC_hat, "p_W_markers": p_WM,
        "X_WC_initial": onboard_camera_pose(s, s.arm.start_positions()),
        "Z1_star_hat": s.Z1_star_hat,
        "beta0": beta0(A, A_hat, X_EC[:3, :3], X_EC_hat[:3, :3]),
        "realizability_residual_px": goal.residual_px,
        # The pose to compare against: the teach pose, or the one that best reproduces the zoom.
        "X_WC_desired": goal.X_WC_goal,
    }
    view = s.teacher.teach_view(s)  # the camera that took the desired image, then
    out["X_W_teacher"], out["A_teacher"] = view.X_WC, view.A
    if goal.X_WC_teach is not None:
        out["X_WC_teach"] = goal.X_WC_teach
    # The depth Z1_star_hat estimates (eq. 59): point 1's at that pose.
    out["Z1_star"] = float(np.linalg.solve(out["X_WC_desired"], np.r_[p_WM[0], 1.0])[2])
    return out


def add_teach_floor(scenario, built, context, truths, recorded, status):
    """Add to ``truths`` what the recorded desired image allows: ``teach_floor_px`` (the
    noise-free image error of the pose that best fits it, :func:`tbz_drake.scene.teach_floor`),
    ``teach_fit_px`` (that pose's error against the recorded image itself), ``teach_spread_px``
    (N, 2: each coordinate's standard deviation over the frames averaged) and, where the camera
    knows its noise, ``teach_floor_predicted_px``
    (:func:`tbz_drake.vision.realizability.predicted_teach_floor`). Nothing is added when the
    image was never recorded."""
    if np.all(np.asarray(status)[:, 0] == STATUS["waiting_for_desired_image"]):
        return
    s = scenario
    floor, X_fit = teach_floor(s, recorded, np.asarray(truths["X_WC_desired"]))
    fit = project_points(marker_positions(s), X_fit, s.A.matrix())[0] - recorded
    truths["teach_floor_px"] = floor
    truths["teach_fit_px"] = float(np.sqrt(np.mean(np.sum(fit * fit, axis=1))))
    recorder = built.diagram.GetSubsystemByName("desired_image")
    spread = recorder.GetOutputPort("p_star_spread").Eval(recorder.GetMyContextFromRoot(context))
    truths["teach_spread_px"] = np.asarray(spread).reshape(-1, 2)
    sigma = s.camera.pixel_noise_px()
    if sigma is not None:
        truths["teach_floor_predicted_px"] = predicted_teach_floor(
            truths["realizability_residual_px"], sigma, len(recorded), s.teacher.teach_frames)


def jsonable(value):
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) and any(isinstance(v, str) for v in value):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.ndarray, list, tuple)):
        return np.asarray(value, dtype=float).tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


class CalibrationWarning(UserWarning):
    """The scenario's calibration estimates void the paper's stability condition."""


def _stretches(t, values):
    """``(value, start, end)`` of each run of equal ``values`` (1-D) over the times ``t``;
    ``end`` is the first sample with another value (or the last sample's time)."""
    k = 0
    while k < len(values):
        j = k
        while j + 1 < len(values) and values[j + 1] == values[k]:
            j += 1
        yield values[k], float(t[k]), float(t[j + 1] if j + 1 < len(t) else t[j])
        k = j + 1


def status_intervals(t, codes):
    """``{status name: [[start, end], ...]}`` of every stretch of a non-``ok`` status.

    ``end`` is the first sample with another status (or the last sample's time)."""
    out = {}
    names = {code: name for name, code in STATUS.items()}
    for code, start, end in _stretches(t, np.asarray(codes, dtype=float).reshape(-1)):
        if code != STATUS["ok"]:
            out.setdefault(names[code], []).append([start, end])
    return out


def flag_intervals(t, flags):
    """``[[start, end], ...]``: the stretches where a yes/no series is yes (``end`` as in
    :func:`status_intervals`)."""
    yes = np.asarray(flags, dtype=float).reshape(-1) > 0.5
    return [[start, end] for value, start, end in _stretches(t, yes) if value]


#: A joint this close to a position limit [rad] counts as at the limit (the twist mapper stops
#: joints within 0.02 rad of a limit from moving further).
AT_LIMIT = 0.025
#: Below this smallest singular value of the flange Jacobian the arm counts as at a singularity
#: (about a third of its value at the default poses, 0.15).
SINGULAR = 0.05


def diagnose(scenario, q, converged, status, intervals=None):
    """Why a run ended where it did: ``converged``; a goal out of reach (a joint at its limit,
    or the arm at a singularity, whatever the final status); the final status if it is not
    ``ok`` (with how many times the arm backed out, for a feature lost for good); or simply
    not yet converged. ``q`` is the arm's final positions."""
    if converged:
        return "converged"
    kinematics = scenario.arm.kinematics()
    lower, upper = kinematics.lower, kinematics.upper
    at_limit = np.flatnonzero((q <= lower + AT_LIMIT) | (q >= upper - AT_LIMIT))
    causes = []
    if at_limit.size:
        joints = ", ".join(str(k + 1) for k in at_limit)
        causes.append(f"joint {joints} at its limit")
    sigma = kinematics.smallest_singular_value(q)
    if sigma < SINGULAR:
        causes.append(f"the arm at a singularity (smallest singular value {sigma:.3g})")
    ending = ""
    if status != "ok":
        since = (intervals or {}).get(status, [[None]])[-1][0]
        ending = f"status {status}" + ("" if since is None else f" since {since:.2f} s")
        backed = len((intervals or {}).get("backing_out", []))
        if status == "features_lost" and backed:
            ending += f", after backing out {backed} time{'s' if backed > 1 else ''}"
    if causes:
        return "goal unreachable: " + "; ".join(causes) + (f" ({ending})" if ending else "")
    if ending:
        return f"ended with {ending}"
    return "not converged within the duration"
