"""The free-flying camera (``arm: !FreeFlying {}``) against the same controller's math looped in
plain numpy, and against the Machine Vision Toolbox's IBVS, side by side in one run.

Three loops of the same length (``--duration``, 20 s: 600 control steps at 30 Hz), each timed
over ``--repeats`` rounds, interleaved, best and median of each:

* **drake**: the default teach-by-zooming run on the free-flying camera, its simulation alone
  (``Simulator.AdvanceTo``; the diagram is built before the clock starts) -- the ideal cameras,
  the desired-image recorder, the fused ``!Tbz`` controller (precision stage and measured
  Jacobian included), the body system and the logger;
* **numpy**: the same controller's math, the very ``FusedTick`` object the diagram's controller
  system calls, looped over the same frames in plain Python: the camera projects the markers
  with the ideal camera's pinhole arithmetic (``tbz_drake.vision.camera.pinhole_rows``) on the
  camera's pose composed in numpy (``projection_rows``; the system composes it with Drake's
  ``RigidTransform``, the same to 1e-13 px), the desired image is held from the zoomed fixed
  camera's frame at the same time, and the flange moves along the held twist for a frame
  (``tbz_drake.geometry.screw_step``, as the body system does); no Drake at all;
* **mvtb** (when ``machinevision-toolbox-python`` is installed, ``pip install
  machinevision-toolbox-python``): its ``IBVS`` class, 4 points, 600 steps, the peer a user
  would pick for a study of the law alone; and beside it **drake_ibvs**, the free-flying run
  with the project's own IBVS (``controller: !Ibvs {}``), the same law as the toolbox's.

Targets (issue "any arm behind one seam"): drake at most 2x numpy; drake no slower per control
step than mvtb. Both loops' final image errors are printed too: they do the same work.

    python benchmarks/bench_free_flying.py [--duration 20] [--repeats 5] [--only LOOP]

``--only drake|numpy|mvtb`` runs one loop once, for an instruction count that a busy machine
does not move (docs/benchmarks.md gives the commands).
"""

import argparse
import contextlib
import io
import statistics
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from tbz_drake.builder import build_diagram
from tbz_drake.control.fused import output_slices
from tbz_drake.geometry import screw_step
from tbz_drake.scenario import load_scenario
from tbz_drake.scene import marker_positions
from tbz_drake.signals import NO, YES
from tbz_drake.vision.camera import pinhole_rows, project_points, projection_rows

SCENARIO = "{{arm: !FreeFlying {{}}, duration: {duration}}}"
#: The same run with the project's IBVS, the law the toolbox's peer runs.
SCENARIO_IBVS = "{{arm: !FreeFlying {{}}, controller: !Ibvs {{}}, duration: {duration}}}"


def time_drake(scenario):
    """``(seconds, final pixels)`` of the diagram's simulation."""
    built = build_diagram(scenario)
    simulator = Simulator(built.diagram)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(scenario.duration)
    wall = time.perf_counter() - start
    _, series = built.logs(simulator.get_context())
    return wall, series["pixels"][-1]


def numpy_loop(scenario):
    """The loop in plain numpy; returns ``(seconds, the last frame's pixels)``."""
    s = scenario
    built = build_diagram(s)  # only to take its controller's math object, not to simulate
    tick = built.controller.diagram.GetSubsystemByName("tbz_controller").tick
    out = output_slices()
    p_WM, A, X_EC = marker_positions(s), s.A.matrix(), s.X_EC.matrix()
    teacher = s.teacher
    p_star_view = project_points(p_WM, teacher.X_WF.matrix(), teacher.A_star.matrix())[0]
    X_WE = s.arm.kinematics().flange_pose(s.arm.start_positions()).ravel().tolist()
    period = 1.0 / s.camera_rate_hz
    steps = round(s.duration * s.camera_rate_hz)
    valid = np.ones(len(p_WM))
    points = p_WM.tolist()

    def pixels_at(X_WE):
        P = projection_rows(A, np.reshape(X_WE, (4, 4)) @ X_EC, np.eye(4))  # world points
        return np.array(pinhole_rows(P, points)[0])

    start = time.perf_counter()
    state = tick.initial_state()
    p_star, recorded = np.zeros(2 * len(p_WM)), NO
    for k in range(steps):
        pixels = pixels_at(X_WE)
        if recorded == NO and k * period >= teacher.zoom_end - 1e-9:
            p_star, recorded = p_star_view.ravel(), YES
        state = tick.step(state, pixels, valid, p_star, recorded, X_WE=np.array(X_WE))
        X_WE = screw_step(X_WE, state[out["w_E"]], state[out["v_E"]], period)
    wall = time.perf_counter() - start
    return wall, pixels  # the last frame the controller saw, as the run logs it at its end


def mvtb_loop(steps):
    """The Machine Vision Toolbox's IBVS, 4 points, ``steps`` steps (``eterm=0``: it never
    stops early); ``(seconds, steps run)``, or None when the toolbox is not installed."""
    try:
        from machinevisiontoolbox import IBVS, CentralCamera
        from spatialmath import SE3
    except ImportError:
        return None
    camera = CentralCamera.Default(pose=SE3.Trans(1, 1, -2))
    P = np.array([[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]]).T
    pd = 200 * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]).T + camera.pp.reshape(2, 1)
    ibvs = IBVS(camera, P=P, p_d=pd, eterm=0.0, graphics=False, verbose=False)
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):  # it prints how it ended
        ibvs.run(steps)
    return time.perf_counter() - start, len(ibvs.history)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--only", choices=("drake", "numpy", "mvtb"),
                        help="run that loop once and print its time, for an instruction "
                             "count (docs/benchmarks.md)")
    args = parser.parse_args()
    scenario = load_scenario(text=SCENARIO.format(duration=args.duration))
    steps = round(args.duration * scenario.camera_rate_hz)
    if args.only:
        run = {"drake": lambda: time_drake(scenario), "numpy": lambda: numpy_loop(scenario),
               "mvtb": lambda: mvtb_loop(steps)}[args.only]
        measured = run()
        if measured is None:
            raise SystemExit("mvtb: not installed (pip install machinevision-toolbox-python)")
        print(f"{args.only}: {measured[0]:.3f} s for {steps} control steps")
        return
    ibvs = load_scenario(text=SCENARIO_IBVS.format(duration=args.duration))
    times = {"drake": [], "numpy": [], "drake_ibvs": [], "mvtb": []}
    final, mvtb_steps = {}, steps
    for _ in range(args.repeats):
        wall, final["drake"] = time_drake(scenario)
        times["drake"].append(wall)
        wall, final["numpy"] = numpy_loop(scenario)
        times["numpy"].append(wall)
        times["drake_ibvs"].append(time_drake(ibvs)[0])
        measured = mvtb_loop(steps)
        if measured is not None:
            times["mvtb"].append(measured[0])
            mvtb_steps = measured[1]
    desired = project_points(marker_positions(scenario), scenario.teacher.X_WF.matrix(),
                             scenario.teacher.A_star.matrix())[0].ravel()
    print(f"{steps} control steps ({args.duration:g} s at {scenario.camera_rate_hz:g} Hz), "
          f"{args.repeats} rounds; best / median [s], and per step [ms]")
    for name, values in times.items():
        if not values:
            print(f"  {name:<10} not measured (pip install machinevision-toolbox-python)")
            continue
        best, median = min(values), statistics.median(values)
        n = mvtb_steps if name == "mvtb" else steps
        print(f"  {name:<10} {best:7.3f} / {median:7.3f}   {1e3 * best / n:6.3f} ms a step"
              + (f" ({n} steps)" if name == "mvtb" else ""))
    best = {name: min(v) for name, v in times.items() if v}
    print(f"  drake / numpy   {best['drake'] / best['numpy']:.2f}x best, "
          f"{statistics.median(times['drake']) / statistics.median(times['numpy']):.2f}x "
          "median (target <= 2)")
    if "mvtb" in best:
        for name in ("drake", "drake_ibvs"):
            per_step = (best[name] / steps) / (best["mvtb"] / mvtb_steps)
            print(f"  {name + ' / mvtb':<17} {per_step:.2f}x per step, best (target <= 1)")
    for name in ("drake", "numpy"):
        e = (final[name] - desired).reshape(-1, 2)
        print(f"  {name} final image error {np.sqrt(np.mean(np.sum(e * e, axis=1))):.4f} px RMS "
              "against the zoomed image")


if __name__ == "__main__":
    main()
