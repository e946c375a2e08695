"""Simulate a scenario and judge the run, in one call: :func:`simulate` builds the diagram
(:func:`~tbz_drake.builder.build_diagram`), runs Drake's ``Simulator`` on it and returns the
results that ``results.json`` holds, with the ground truth, the teach floor, the verdict and
the diagnosis of :mod:`tbz_drake.evaluation`. The command line (``tbz-drake run``) is a thin
driver around it: progress, Meshcat, the output files.
"""

import signal
import time
import warnings

import numpy as np
from pydrake.systems.analysis import Simulator

from tbz_drake.builder import build_diagram
from tbz_drake.cameras.render_worker import RenderProcessError
from tbz_drake.control.joint_qp import CONSTRAINTS
from tbz_drake.evaluation import (
    CalibrationWarning,
    add_teach_floor,
    diagnose,
    flag_intervals,
    jsonable,
    status_intervals,
    truth,
    verdict,
)
from tbz_drake.provenance import provenance
from tbz_drake.scene import marker_positions, onboard_camera_pose
from tbz_drake.signals import status_name
from tbz_drake.vision.camera import project_points


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived while simulating (a ``BaseException``, as
    ``KeyboardInterrupt`` is, so that no ``except Exception`` swallows it). A signal handler
    raises it (the command line's, :func:`tbz_drake.app.interrupt.interruptible`);
    :func:`simulate` keeps what ran and says so in its results."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def exit_code(self):
        """The shell's code for a process ended by this signal: ``128 + signum``."""
        return 128 + self.signum

    @property
    def name(self):
        return signal.Signals(self.signum).name


def simulate(scenario, *, meshcat=None, record=False, realtime_rate=0.0, monitor=None,
             built=None, command=None):
    """Build, simulate and judge ``scenario``; return the ``results.json`` dictionary plus
    ``wall_time_s`` (which the command line writes to ``timing.json``, so that ``results.json``
    is the same for the same scenario and seed).

    Keys: ``t``, ``e_w``, ``e_v``, ``e_p`` (pixel error of point 1 against the recorded desired
    image, from the start), ``w_E``, ``v_E``, ``q``,
    ``qdot`` (time series), ``desired_pixels`` (the recorded ``p*``, N x 2), ``intervals``
    (:func:`~tbz_drake.evaluation.status_intervals`), ``final`` (``X_WC``, ``pixel_error``
    per marker, ``e_w``, ``e_v``, ``converged`` and its ``verdict``
    (:func:`~tbz_drake.evaluation.verdict`), ``status``, ``reason`` from
    :func:`~tbz_drake.evaluation.diagnose`), ``truth`` (:func:`~tbz_drake.evaluation.truth`
    and :func:`~tbz_drake.evaluation.add_teach_floor`), ``provenance``
    (:func:`~tbz_drake.provenance.provenance`).
    ``monitor(context)`` is called every simulator step, e.g. for a progress bar.

    With ``meshcat`` the run is shown there (arm, target, frustums, rays); with ``record`` it
    is also recorded and the recording published, ready for
    :func:`tbz_drake.app.replay.write_replay`. ``realtime_rate`` > 0 paces the simulation (1.0 to
    watch it live).

    ``command`` is the command line recorded in ``provenance`` (default ``sys.argv``).

    ``built`` is an already built :class:`~tbz_drake.builder.TbzDiagram` of ``scenario`` (with
    the same ``meshcat``), to simulate in place of building one; it is used once.

    A run that an :class:`Interrupted` stops (SIGINT or SIGTERM under a handler that raises it)
    keeps what ran: ``final.interrupted`` names the signal.

    Warns with :class:`~tbz_drake.evaluation.CalibrationWarning` before simulating when
    ``beta0 <= 0`` (eq. 45's condition fails, so exponential convergence is not guaranteed).
    """
    if built is None:
        built = build_diagram(scenario, meshcat=meshcat)
    truths = truth(scenario)
    if truths["beta0"] <= 0:
        warnings.warn(
            f"beta0 = {truths['beta0']:.3f} <= 0: with these estimates of A and R_EC the "
            "rotation controller's stability condition (Property 1, eq. 45) fails; the run "
            "may not converge", CalibrationWarning, stacklevel=2)
    simulator = Simulator(built.diagram)  # a fresh context: every run starts the same
    context = simulator.get_mutable_context()
    if monitor is not None:
        simulator.set_monitor(monitor)
    # An arm behind LCM lives in real time: the loop keeps its pace.
    simulator.set_target_realtime_rate(1.0 if built.link is not None else realtime_rate)
    recording = record and built.visualizer is not None
    if recording:
        built.visualizer.StartRecording(set_transforms_while_recording=realtime_rate > 0)
    simulator.Initialize()
    start = time.perf_counter()
    interrupted = None
    # Why the diagram itself ended the run early (the link's watchdog, a dead render process).
    stopped = None
    try:
        status = simulator.AdvanceTo(scenario.duration)
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            stopped = " ".join(status.message().split())
    except Interrupted as error:  # SIGINT or SIGTERM under a handler that raises it
        interrupted = error
    except RenderProcessError as error:  # the camera's render process died: keep what ran
        stopped = " ".join(str(error).split())
    wall = time.perf_counter() - start
    if recording:
        built.visualizer.StopRecording()
        built.visualizer.PublishRecording()

    t, series = built.logs(context)
    add_teach_floor(scenario, built, context, truths, series["p_star"][-1].reshape(-1, 2),
                    series["status"])
    kinematics = scenario.arm.kinematics()
    nq = kinematics.num_positions
    pixels, p_star = series["pixels"].copy(), series["p_star"]
    if len(pixels) > 1:
        # The log's sample at t = 0 holds the camera's initial state, from before its first
        # frame (all zeros); the frame at t = 0 is the next sample's.
        pixels[0] = pixels[1]
    # Against the recorded desired image throughout (p* is logged as zeros until it is held).
    e_p = pixels[:, :2] - p_star[-1, :2]
    q_final = built.positions(context)
    X_WC = onboard_camera_pose(scenario, q_final)
    final_pixels = project_points(marker_positions(scenario), X_WC, scenario.A.matrix())[0]
    pixel_error = np.linalg.norm(final_pixels - p_star[-1].reshape(-1, 2), axis=1)
    e_w, e_v = series["e_w"][-1], series["e_v"][-1]
    status_code = series["status"][-1][0]
    converged, detail = verdict(scenario, t, series, truths,
                                (kinematics.lower, kinematics.upper))
    if interrupted is not None:
        converged, detail = False, f"interrupted by {interrupted.name} at {t[-1]:.2f} s"
    elif stopped is not None:
        converged, detail = False, f"stopped at {context.get_time():.2f} s: {stopped}"
    converged = bool(converged)
    status = status_name(status_code)
    intervals = status_intervals(t, series["status"])
    if "backing_out" in series and series["backing_out"].any():
        intervals["backing_out"] = flag_intervals(t, series["backing_out"])
    results = {
        "t": t, "e_w": series["e_w"], "e_v": series["e_v"], "e_p": e_p,
        "w_E": series["w_E"], "v_E": series["v_E"], "q": series["state"][:, :nq],
        "qdot": series["state"][:, nq:],
        "desired_pixels": p_star[-1].reshape(-1, 2),
        # Which limits held the mapper's joint velocities, frame by frame, and how often.
        "mapper_bound": series["mapper_bound"],
        "mapper_bound_frames": {name: int(series["mapper_bound"][:, k].sum())
                                for k, name in enumerate(CONSTRAINTS)},
        "intervals": intervals,
        **{name: series[name][:, 0] for name in ("stage", "z1_star_hat", "caution",
                                                  "features_in_use") if name in series},
        "final": {"X_WC": X_WC, "pixel_error": pixel_error, "e_w": e_w, "e_v": e_v,
                  "converged": converged, "verdict": detail, "status": status,
                  "reason": (detail if interrupted is not None or stopped is not None else
                             diagnose(scenario, q_final, converged, status, intervals)),
                  "interrupted": None if interrupted is None else interrupted.name,
                  "stopped": stopped},
        "truth": truths,
        **({} if built.link is None else {"link": built.link_report(context)}),
        "provenance": provenance(scenario, command),
        "wall_time_s": wall,
    }
    return jsonable(results)
