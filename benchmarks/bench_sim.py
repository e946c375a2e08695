"""Real-time factor of the teach-by-zooming diagram, with ideal or rendered cameras.

Ideal cameras (default): times a TBZ run (20 s of simulated time), with and without the
precision stage, and, as a peer measured in the same run, the same diagram with the controllers'
output held at zero (no desired image is ever recorded), so the ratio shows what servoing adds.
The ratios to trust are the lockstep ones: the runs advanced 0.1 s of simulated time each in
turn (:func:`lockstep`), so that a slow spell of the machine falls on all of them alike.
Target: RTF >= 20. It also times the default run with the arm's QP mapper (``arm: !Simulated
{mapper: !Qp {}}``) beside the default DLS mapper: target at most 1.10x. The runs are
interleaved, a round of each in turn, and the QP's ratio, like the default's against the idle
diagram, is given best against best and per round (a round's runs are seconds apart, so a slow
spell of the machine tends to fall on all of them). Whole runs vary by +-30% on a shared
machine, so it also replays each mapper alone on the ticks of its own run (every ``solve`` call
recorded) and prints what the QP's extra time a tick adds to the DLS run. Last, the budget of
the ideal path: timers around each Python system of the loop, in the default run and in the idle
one, per control tick, with the rest (C++ and the framework) as the wall less the timed parts:
where the default's extra cost over the idle diagram goes (target: at most 1.15x). Since whole
runs vary, the fused controller's frame (``FusedTick.step``) is also replayed alone on the ticks
of both runs, and its extra is given as a share of the idle run's wall time.

Rendered cameras (``--camera rendered``): times the same TBZ run with Drake's VTK renderer at
640x480 and 30 Hz (``--supersample`` to anti-alias), rendering the camera-in-hand in its own
process (the default) and in the loop, against the ideal-camera run as the peer.
Then the per-frame budget, measured inside a run rendering in the loop: timers around every
Python callback of the diagram (the on-board render, the fixed camera's renders, the skew
warp, extraction, the estimator and controllers, the twist-to-joints mapping), and, for what
is C++ only (the plant steps, the arm's controller, the logger and the framework's events),
the wall time of the same diagram with ideal cameras and the controllers idle, less its own
Python callbacks. The parts are printed per on-board frame with what they leave unexplained,
which should stay within 10%
of the wall time. Last, the CPU time of a frame, all threads, in the loop's process and in the
render process: RTF 2 on 2 cores allows 33.3 core-ms a frame, however the work is split.
Target: RTF >= 2, where rendering is the bottleneck.

Each figure is the best of ``--repeats`` runs (rounds, for the ideal cameras): the machine is
shared, and single runs vary by +-30%.

    python benchmarks/bench_sim.py [--camera ideal|rendered] [--duration 20] [--repeats N]
"""

import argparse
import math
import os
import resource
import time

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from tbz_drake.app.feature_accuracy import TargetRenderer
from tbz_drake.builder import build_diagram
from tbz_drake.scenario import load_scenario, merge_scenario
from tbz_drake.scene import onboard_camera_pose
from tbz_drake.systems.rendered_camera import camera_info, color_camera, finish_image
from tbz_drake.vision.markers import extract_markers, plane_layout


def wall_time(scenario):
    built = build_diagram(scenario)
    simulator = Simulator(built.diagram)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(scenario.duration)
    return time.perf_counter() - start


#: The slice of simulated time [s] that :func:`lockstep` advances each diagram by in turn.
LOCKSTEP_SLICE_S = 0.1


def lockstep(scenarios, duration, slice_s=LOCKSTEP_SLICE_S):
    """The wall time [s] of each of ``scenarios``' runs to ``duration``, advanced in lockstep:
    ``slice_s`` of simulated time each in turn, the order rotated each slice. A slow spell of
    the shared machine (seconds long) then falls on every run alike, so their ratio holds
    where whole runs one after the other vary by +-30%. Also returns the simulators, at
    ``duration`` (the slices change no run: a simulator's events are the same)."""
    sims = []
    for scenario in scenarios:
        simulator = Simulator(build_diagram(scenario).diagram)
        simulator.Initialize()
        sims.append(simulator)
    walls = [0.0] * len(sims)
    slices = max(1, math.ceil(duration / slice_s - 1e-9))
    for k in range(slices):
        t = duration if k == slices - 1 else (k + 1) * slice_s
        for i in np.roll(np.arange(len(sims)), -k).tolist():
            start = time.perf_counter()
            sims[i].AdvanceTo(t)
            walls[i] += time.perf_counter() - start
    return walls, sims


def spread(ratios, digits):
    """``"<median>x median, <least>-<most>x"`` of ``ratios``."""
    r = np.asarray(ratios)
    return (f"{np.median(r):.{digits}f}x median, {r.min():.{digits}f}-{r.max():.{digits}f}x")


def best(function, repeats):
    return min(function() for _ in range(repeats))


def print_rows(rows, duration, peer):
    print(f"{'':46s} {'wall s':>8s} {'RTF':>7s} {'ratio':>7s}")
    for name, wall in rows:
        print(f"{name:46s} {wall:8.2f} {duration / wall:7.1f} {wall / peer:7.2f}")


#: The ideal path's rows: each Python system of the loop on its own.
IDEAL_BUDGET = {
    "fused controller (all of !Tbz, the default)": [("tbz_drake.systems.tbz_tick",
                                                     "FusedTbzController", "_update")],
    "homography estimator": [("tbz_drake.systems.homography_estimator", "HomographyEstimator",
                              "_update")],
    "rotation law (eq. 42)": [("tbz_drake.systems.rotation_controller", "RotationController",
                               "_update")],
    "translation law (eq. 60)": [("tbz_drake.systems.translation_controller",
                                  "TranslationController", "_update")],
    "precision stage": [("tbz_drake.systems.precision_stage", "PrecisionStageSystem",
                         "_update")],
    "desired-image recorder": [("tbz_drake.systems.desired_image", "DesiredImageRecorder",
                                "_update")],
    "twist to joints (mapper)": [("tbz_drake.systems.twist_to_joint_velocity",
                                  "EndEffectorTwistToJointVelocity", "_calc")],
    "ideal cameras": [("tbz_drake.systems.ideal_camera", "IdealPointCamera", "_update")],
}


#: Budget rows of a rendered run -> ``(module, class, method)`` of the Python callbacks timed
#: for each; the loop's own systems are :data:`IDEAL_BUDGET`'s, grouped.
BUDGET = {
    "on-board render": [("tbz_drake.systems.rendered_camera", "OnboardRenderedCamera",
                         "render")],
    "on-board camera: waiting for the render process": [
        ("tbz_drake.systems.render_process", "ProcessRenderedCamera", "_update")],
    "fixed camera's renders (amortised)": [("tbz_drake.systems.rendered_camera",
                                            "ZoomingRenderedCamera", "_update")],
    "supersample + skew warp": [("tbz_drake.systems.rendered_camera", "OnboardRenderedCamera",
                                 "finish")],
    "marker extraction": [("tbz_drake.systems.marker_extractor", "MarkerFeatureExtractor",
                           "_detect")],
    "estimator and controllers": [
        target for row in ("fused controller (all of !Tbz, the default)",
                           "homography estimator", "rotation law (eq. 42)",
                           "translation law (eq. 60)", "precision stage",
                           "desired-image recorder") for target in IDEAL_BUDGET[row]],
    "twist to joints, cameras' poses (Python)": (IDEAL_BUDGET["twist to joints (mapper)"]
                                                 + IDEAL_BUDGET["ideal cameras"]),
}


class Timers:
    """Wall-clock timers around the callbacks of ``budget`` (default :data:`BUDGET`), installed
    on the classes (so systems built while installed are timed). Each row gets its own time
    only: a callback that another one triggers (the extractor, evaluated when the estimator
    reads its pixels) is taken out of the outer row."""

    def __init__(self, budget=None):
        import importlib

        self._budget = BUDGET if budget is None else budget
        self.totals = dict.fromkeys(self._budget, 0.0)
        self._saved = []
        self._stack = []  # [row, time spent in nested timed calls]
        for row, targets in self._budget.items():
            for module, cls_name, method in targets:
                cls = getattr(importlib.import_module(module), cls_name)
                original = getattr(cls, method)
                self._saved.append((cls, method, original))
                setattr(cls, method, self._wrap(row, original))

    def _wrap(self, row, original):
        def timed(*args, **kwargs):
            frame = [row, 0.0]
            self._stack.append(frame)
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                self._stack.pop()
                self.totals[row] += elapsed - frame[1]
                if self._stack:
                    self._stack[-1][1] += elapsed
        return timed

    def reset(self):
        self.totals = dict.fromkeys(self._budget, 0.0)

    def remove(self):
        for cls, method, original in self._saved:
            setattr(cls, method, original)


def process_cpu_s(pid):
    """User and system CPU time [s] of process ``pid`` and its threads so far (Linux)."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_per_frame(scenario):
    """``(wall s, {part: CPU ms per on-board frame})`` of one run of ``scenario`` with the
    render process: the loop's process (all its threads) and the render process."""
    from tbz_drake.systems.render_process import ProcessRenderedCamera

    built = build_diagram(scenario)
    worker = next(s for s in built.diagram.GetSubsystemByName("onboard_camera").GetSystems()
                  if isinstance(s, ProcessRenderedCamera)).process
    simulator = Simulator(built.diagram)
    simulator.Initialize()
    main0, worker0 = resource.getrusage(resource.RUSAGE_SELF), process_cpu_s(worker.pid)
    start = time.perf_counter()
    simulator.AdvanceTo(scenario.duration)
    wall = time.perf_counter() - start
    main1, worker1 = resource.getrusage(resource.RUSAGE_SELF), process_cpu_s(worker.pid)
    frames = scenario.duration * scenario.camera_rate_hz
    main = (main1.ru_utime + main1.ru_stime) - (main0.ru_utime + main0.ru_stime)
    return wall, {"the loop's process": 1e3 * main / frames,
                  "the render process": 1e3 * (worker1 - worker0) / frames}


def budget(rendered, idle, timers):
    """``(wall s of the rendered run, {row: s}, frames)``: the timed parts of a rendered run,
    and the C++-only rest from the idle ideal-camera run (module docstring)."""
    timers.reset()
    wall_idle = wall_time(idle)
    cpp_rest = wall_idle - sum(timers.totals.values())
    timers.reset()
    wall = wall_time(rendered)
    parts = dict(timers.totals)
    parts["plant steps, arm control, logger, events (C++; idle run)"] = cpp_rest
    return wall, parts, rendered.duration * rendered.camera_rate_hz


def ideal_budget(tbz, idle, rounds):
    """Where the default run's time goes beyond the idle diagram's: each Python system's time
    per control tick in both runs (best of ``rounds``, interleaved), and the rest (the C++ and
    the framework), as ``{row: (default us, idle us)}`` and the two walls."""
    timers = Timers(IDEAL_BUDGET)
    best_rows, walls = {}, {}
    try:
        for _ in range(rounds):
            for name, scenario in (("default", tbz), ("idle", idle)):
                timers.reset()
                wall = wall_time(scenario)
                if wall < walls.get(name, np.inf):
                    walls[name] = wall
                    best_rows[name] = dict(timers.totals)
                    best_rows[name]["rest (C++ plant, arm control, logger, framework)"] = (
                        wall - sum(timers.totals.values()))
    finally:
        timers.remove()
    ticks = tbz.duration * tbz.camera_rate_hz
    rows = {row: (1e6 * best_rows["default"][row] / ticks, 1e6 * best_rows["idle"][row] / ticks)
            for row in best_rows["default"]}
    return rows, walls


def frame_costs(scenario, frames=60):
    """Milliseconds per frame (best of ``frames``) of rendering, the warp and extraction, for
    the on-board camera at the start pose (the arm is folded out of the view), and the mean CPU
    time of the three a frame, over all threads (the renderer's own among them)."""
    renderer = TargetRenderer()
    A = scenario.A.matrix()
    X_WC = onboard_camera_pose(scenario, scenario.arm.start_positions())
    layout = plane_layout(scenario.target.markers_T)
    width, height = scenario.image_width, scenario.image_height
    g, info = camera_info(A, width, height, scenario.camera.supersample)
    camera = color_camera(info)
    world = renderer.query.inspector().world_frame_id()
    costs = {"render (VTK)": [], "supersample + skew warp": [], "marker extraction": []}
    usage = resource.getrusage(resource.RUSAGE_SELF)
    cpu0 = usage.ru_utime + usage.ru_stime
    for k in range(frames):
        X = X_WC.copy()
        X[0, 3] += 1e-4 * k  # a new pose every frame, as in a run
        t0 = time.perf_counter()
        raw = renderer.query.RenderColorImage(camera, world, RigidTransform(X)).data
        t1 = time.perf_counter()
        image = finish_image(raw, A, width, g, scenario.camera.supersample)
        t2 = time.perf_counter()
        extract_markers(image, layout=layout)
        t3 = time.perf_counter()
        for name, cost in zip(costs, (t1 - t0, t2 - t1, t3 - t2), strict=False):
            costs[name].append(cost)
    usage = resource.getrusage(resource.RUSAGE_SELF)
    result = {name: 1e3 * float(np.min(values)) for name, values in costs.items()}
    result["all three, CPU time (mean, all threads)"] = (
        1e3 * (usage.ru_utime + usage.ru_stime - cpu0) / frames)
    return result


def recorded_calls(scenario, cls, method):
    """The arguments of every call of ``cls.method`` while ``scenario`` simulates, as
    ``[(instance, args, kwargs)]`` (copies: the state a call is given is the Context's). A
    ``plant_context`` (the mapper's scratch in the run's Context, gone with the run) is not
    kept: a replay computes in the caller's own."""
    calls, original = [], getattr(cls, method)

    def copy(value):  # arrays copied; None, numbers and flags as they are
        return np.array(value) if isinstance(value, (np.ndarray, list, tuple)) else value

    def recording(self, *args, **kwargs):
        kept = {key: copy(value) for key, value in kwargs.items() if key != "plant_context"}
        calls.append((self, [copy(a) for a in args], kept))
        return original(self, *args, **kwargs)

    setattr(cls, method, recording)
    try:
        wall_time(scenario)
    finally:
        setattr(cls, method, original)
    return calls


def mapper_ticks(scenario):
    """``[(mapper, args, kwargs)]``: every call of the run's mapper's ``solve``."""
    from tbz_drake.systems.twist_to_joint_velocity import EndEffectorTwistToJointVelocity

    return recorded_calls(scenario, EndEffectorTwistToJointVelocity, "solve")


def replay_us(calls, method="solve"):
    """Mean wall time [us] of one call of ``method`` over the recorded ``calls``."""
    start = time.perf_counter()
    for instance, args, kwargs in calls:
        getattr(instance, method)(*args, **kwargs)
    return (time.perf_counter() - start) / len(calls) * 1e6


def controller_cost(tbz, idle, rounds):
    """The fused controller's frame (``FusedTick.step``) alone, replayed on the ticks of the
    default run and of the idle one (interleaved ``rounds`` times, the best of each):
    ``(default us, idle us, ticks)``."""
    from tbz_drake.control.fused import FusedTick

    default = recorded_calls(tbz, FusedTick, "step")
    idle_calls = recorded_calls(idle, FusedTick, "step")
    times = [(replay_us(default, "step"), replay_us(idle_calls, "step")) for _ in range(rounds)]
    return min(t[0] for t in times), min(t[1] for t in times), len(default)


def mapper_cost(dls, qp, rounds):
    """Each mapper alone, replayed on the ticks of its own run (interleaved ``rounds`` times,
    the best of each): ``(dls us, qp us, ticks)`` per ``solve``."""
    dls_calls, qp_calls = mapper_ticks(dls), mapper_ticks(qp)
    times = [(replay_us(dls_calls), replay_us(qp_calls)) for _ in range(rounds)]
    return min(t[0] for t in times), min(t[1] for t in times), len(qp_calls)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--camera", choices=("ideal", "rendered"), default="ideal")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=None,
                        help="runs per figure (default 5 ideal, 2 rendered)")
    parser.add_argument("--supersample", type=int, default=1)
    args = parser.parse_args()
    tbz = load_scenario(text=f"{{duration: {args.duration}}}")
    # The peer: the desired image is never recorded, so the controllers output zero twist.
    idle = merge_scenario(tbz, f"{{teacher: !Zooming {{zoom_start: {2 * args.duration}, "
                               f"zoom_end: {2 * args.duration}}}}}")
    if args.camera == "ideal":
        repeats = args.repeats or 5
        paper = merge_scenario(tbz, "{controller: !Tbz {refine: !NoRefine {}}}")
        qp = merge_scenario(tbz, "{arm: !Simulated {mapper: !Qp {}}}")
        # Interleaved: each round runs every scenario once, so that a slow spell of the shared
        # machine falls on all of them alike, and each pair of one round gives a ratio.
        names = ["TBZ run (default: precision stage), ideal",
                 "TBZ run, refine: !NoRefine (the paper's laws)",
                 "same diagram, controllers idle", "TBZ run, arm mapper !Qp (one QP per tick)"]
        walls = [[], [], [], []]
        for _ in range(repeats):
            for k, scenario in enumerate((tbz, paper, idle, qp)):
                walls[k].append(wall_time(scenario))
        rows = [(name, min(w)) for name, w in zip(names, walls, strict=False)]
        print_rows(rows, args.duration, rows[2][1])
        print("target: RTF >= 20 for the TBZ run")
        per_round = np.array(walls[0]) / np.array(walls[2])
        print(f"the default against the idle diagram, per round (seconds apart): "
              f"{spread(per_round, 2)}")
        per_round = np.array(walls[3]) / np.array(walls[0])
        print(f"the QP mapper against DLS (the default): {rows[3][1] / rows[0][1]:.2f}x best "
              f"against best; per round {spread(per_round, 2)}")
        locked = np.array([lockstep((tbz, idle, qp), args.duration)[0] for _ in range(repeats)])
        print(f"in lockstep ({LOCKSTEP_SLICE_S:g} s of each run in turn), {repeats} runs each:")
        for label, ratio, target in (
                ("the default against the idle diagram", locked[:, 0] / locked[:, 1], 1.15),
                ("the QP mapper against DLS (the default)", locked[:, 2] / locked[:, 0], 1.10)):
            print(f"  {label} {spread(ratio, 3)} (target: at most {target:.2f}x)")
        dls_us, qp_us, ticks = mapper_cost(tbz, qp, repeats)
        added = (qp_us - dls_us) * 1e-6 * ticks / rows[0][1]
        print(f"the mapper alone, replayed on its run's {ticks} ticks: DLS {dls_us:.0f} us, QP "
              f"{qp_us:.0f} us a tick;")
        print(f"  the QP adds {100 * added:.1f}% to the DLS run's wall time ({rows[0][1]:.2f} s)")
        ctrl_us, idle_us, ticks = controller_cost(tbz, idle, repeats)
        added = (ctrl_us - idle_us) * 1e-6 * ticks / rows[2][1]
        print(f"the controller alone (FusedTick.step), replayed on its run's {ticks} ticks: "
              f"default {ctrl_us:.0f} us, idle {idle_us:.0f} us a tick;")
        print(f"  the default's extra is {100 * added:.1f}% of the idle run's wall time "
              f"({rows[2][1]:.2f} s; target: the whole run at most 15%)")
        parts, walls = ideal_budget(tbz, idle, repeats)
        print(f"where the default run's time goes, per control tick [us] (best of {repeats} "
              f"timed runs each:")
        print(f"  default {walls['default']:.2f} s, idle {walls['idle']:.2f} s, "
              f"{walls['default'] / walls['idle']:.2f}x; target at most 1.15x)")
        print(f"  {'':50s} {'default':>8s} {'idle':>8s} {'extra':>8s}")
        for row, (default_us, idle_us) in parts.items():
            if default_us == idle_us == 0.0:
                continue  # a system this structure does not have (the chain's, when fused)
            print(f"  {row:50s} {default_us:8.0f} {idle_us:8.0f} {default_us - idle_us:8.0f}")
        return
    repeats = args.repeats or 2
    rendered = merge_scenario(tbz, f"{{camera: !Rendered {{supersample: {args.supersample}}}}}")
    label = f"TBZ run, rendered {rendered.image_width}x{rendered.image_height} " \
            f"{rendered.camera_rate_hz:g} Hz" + (f" x{args.supersample}"
                                                 if args.supersample > 1 else "")
    in_loop = merge_scenario(rendered, "{camera: !Rendered {render: !InLoop {}}}")
    rows = [(label + ", render process", best(lambda: wall_time(rendered), repeats)),
            (label + ", in the loop", best(lambda: wall_time(in_loop), repeats)),
            ("TBZ run, ideal cameras (peer)", best(lambda: wall_time(tbz), max(repeats, 3)))]
    print_rows(rows, args.duration, rows[2][1])
    frames = args.duration * rendered.camera_rate_hz
    print(f"\none on-board frame (best of 60, alone), ms; the run renders {frames:.0f} "
          "on-board frames and 31 fixed-camera frames")
    for name, ms in frame_costs(rendered).items():
        print(f"  {name:42s} {ms:6.2f}")
    timers = Timers()
    try:
        # In the loop's own process, where every part is the loop's: with the render process
        # its threads take the loop's cores too, which no timer in the loop can see.
        wall, parts, frames = budget(in_loop, idle, timers)
    finally:
        timers.remove()
    print(f"\nthe budget of one frame, inside a run rendering in the loop ({wall:.2f} s, RTF "
          f"{args.duration / wall:.2f}), ms per on-board frame:")
    for name, seconds in parts.items():
        print(f"  {name:58s} {1e3 * seconds / frames:6.2f}")
    explained = sum(parts.values())
    print(f"  {'sum of the parts':58s} {1e3 * explained / frames:6.2f}")
    print(f"  {'wall time':58s} {1e3 * wall / frames:6.2f}")
    print(f"  {'unexplained':58s} {1e3 * (wall - explained) / frames:6.2f} "
          f"({(wall - explained) / wall:+.1%} of the wall time)")
    print(f"  RTF 2 needs {1e3 / (2 * rendered.camera_rate_hz):.2f} ms a frame")
    wall, cpu = cpu_per_frame(rendered)
    print(f"\nCPU time per on-board frame [ms], all threads (a run of {wall:.2f} s, RTF "
          f"{args.duration / wall:.2f}):")
    for name, ms in cpu.items():
        print(f"  {name:58s} {ms:6.2f}")
    cores = os.cpu_count()
    print(f"  {'sum':58s} {sum(cpu.values()):6.2f}")
    print(f"  RTF 2 on {cores} cores allows {cores * 1e3 / (2 * rendered.camera_rate_hz):.2f} "
          "core-ms a frame, however the work is split")
    print("target: RTF >= 2 for the rendered TBZ run")


if __name__ == "__main__":
    main()
