"""The benchmarks' own machinery, on runs of a second: a benchmark that cannot run measures
nothing. ``bench_sim.py`` records every call of a system's method during a run and replays the
calls alone; the replay must give what the run computed."""

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from tbz_drake.builder import build_diagram
from tbz_drake.control.fused import FusedTick
from tbz_drake.scenario import load_scenario
from tbz_drake.systems.twist_to_joint_velocity import EndEffectorTwistToJointVelocity

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def benchmark(name):
    """The module ``benchmarks/<name>.py`` (a script folder, not a package)."""
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def recorded_with_results(bench, scenario, cls, method):
    """``bench.recorded_calls`` and, beside it, what each call returned in the run."""
    results, original = [], getattr(cls, method)

    def keep(self, *args, **kwargs):
        result = original(self, *args, **kwargs)
        results.append(np.array(result[0] if isinstance(result, tuple) else result))
        return result

    setattr(cls, method, keep)
    try:
        calls = bench.recorded_calls(scenario, cls, method)
    finally:
        setattr(cls, method, original)
    return calls, results


def test_the_mapper_and_the_controller_replay_as_they_ran():
    bench = benchmark("bench_sim")
    for mapper in ("!Dls {}", "!Qp {}"):
        scenario = load_scenario(text=f"{{duration: 1.0, arm: !Simulated {{mapper: {mapper}}}}}")
        calls, results = recorded_with_results(bench, scenario,
                                               EndEffectorTwistToJointVelocity, "solve")
        assert len(calls) == len(results) >= 30
        for (mapper_system, args, kwargs), result in zip(calls, results, strict=True):
            np.testing.assert_allclose(mapper_system.solve(*args, **kwargs)[0], result,
                                       atol=1e-12)
        assert math.isfinite(bench.replay_us(calls)) and bench.replay_us(calls) > 0
    scenario = load_scenario(text="{duration: 1.0}")
    calls, results = recorded_with_results(bench, scenario, FusedTick, "step")
    assert len(calls) >= 30
    for (tick, args, kwargs), result in zip(calls, results, strict=True):
        np.testing.assert_array_equal(tick.step(*args, **kwargs), result)
    default_us, idle_us, ticks = bench.controller_cost(scenario, scenario, 1)
    assert ticks == len(calls) and default_us > 0 and idle_us > 0


def test_the_noise_table_names_a_run_that_lost_a_feature():
    """Teach by showing at 2 px, seed 36 (a seed no table uses): the default loses a feature
    and does not get it back (issue 37's case), IBVS keeps them all."""
    bench = benchmark("noise_seeds")
    steady, _, converged, _, lost = bench.one_run("tbs", 2.0, 36, 1, 3.0, "default")
    assert lost and not converged and steady > 50.0
    assert not bench.one_run("tbs", 2.0, 36, 1, 3.0, "ibvs")[4]


def test_the_free_flying_loops_do_the_same_work(capsys):
    """``bench_free_flying.py``: the plain loop (the controller's own tick, the camera's and
    the body's arithmetic, no Drake) sees the last frame the diagram's run logs, to 1e-9 px
    over 3 s (the zoom, the hand-over and the precision stage), and ``--only`` runs one loop
    once."""
    bench = benchmark("bench_free_flying")
    scenario = load_scenario(text=bench.SCENARIO.format(duration=3.0))
    _, drake_pixels = bench.time_drake(scenario)
    _, numpy_pixels = bench.numpy_loop(scenario)
    np.testing.assert_allclose(numpy_pixels, drake_pixels, rtol=0, atol=1e-9)
    argv = sys.argv
    sys.argv = ["bench_free_flying.py", "--only", "numpy", "--duration", "1"]
    try:
        bench.main()
    finally:
        sys.argv = argv
    assert capsys.readouterr().out.startswith("numpy: ")


def test_a_long_hold_reads_its_windows_from_the_run(monkeypatch):
    """``long_holds.py`` on a 30 s run: its late windows start where the early one ends (25 s),
    the joints' room and the noise-free image errors are the run's own, computed here again
    from the run's positions."""
    from tbz_drake.scene import true_image_errors

    monkeypatch.syspath_prepend(str(BENCHMARKS))  # it imports noise_seeds.py beside it
    bench = benchmark("long_holds")
    seen = {}

    def keep(*args):
        seen["scenario"], seen["results"] = run(*args)
        return seen["scenario"], seen["results"]

    run = bench.noisy_run
    monkeypatch.setattr(bench, "noisy_run", keep)
    r = bench.hold_run("tbs", 1.0, 3, 30.0)
    s, results = seen["scenario"], seen["results"]
    t, q = np.asarray(results["t"]), np.asarray(results["q"])
    k = s.arm.kinematics()
    late = q[t >= 25.0]
    room = np.minimum(late - k.lower, k.upper - late).min(axis=0)
    assert r["limit"] == room.min() and r["joint"] == room.argmin() + 1
    for window, value in (((t >= 20.0) & (t <= 25.0), r["early"]), (t >= 25.0, r["late"])):
        e = true_image_errors(s, q[window])
        assert value == math.sqrt((e ** 2).mean())
    assert s.camera.noise_px == 1.0 and r["converged"] == results["final"]["converged"]


def test_the_perfect_averager_draws_the_cameras_noise_and_fits_its_mean():
    """``noise_seeds.perfect_averager``: its draws are the on-board camera's (the pixels a run's
    camera gives, less the noise-free projection at that frame's pose), and its error at the
    last frame is, to first order, that of the pose whose mean image since the start (its true
    image plus the mean noise) best fits the best fit to the desired image (a nonlinear fit,
    here)."""
    from pydrake.systems.analysis import Simulator

    from tbz_drake.builder import build_diagram
    from tbz_drake.scene import desired_pixels, marker_positions, onboard_camera_pose, teach_floor
    from tbz_drake.systems.ideal_camera import pixel_noise
    from tbz_drake.vision.camera import project_points
    from tbz_drake.vision.realizability import best_camera_pose

    bench = benchmark("noise_seeds")
    s, r = bench.noisy_run("tbs", 0.5, 3, 30, 4.0, "default")
    built = build_diagram(s)
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(0.11)  # past frame 3 (0.1 s); the arm waits for the desired image
    context = simulator.get_context()
    camera = built.diagram.GetSubsystemByName("onboard_camera")
    pixels = camera.GetOutputPort("pixels").Eval(camera.GetMyContextFromRoot(context))
    plant = built.diagram.GetSubsystemByName("plant")
    q = plant.GetPositions(plant.GetMyContextFromRoot(context))
    p_WM, A = marker_positions(s), s.A.matrix()
    exact = project_points(p_WM, onboard_camera_pose(s, q), A)[0]
    np.testing.assert_allclose(np.asarray(pixels).reshape(-1, 2) - exact,
                               pixel_noise(s.camera.seed, 3, 0.5, (4, 2)), atol=1e-9)

    start = 2.0
    (last,) = bench.perfect_averager(s, r, [start], window_s=1e-6)
    floor, X_best = teach_floor(s, r["desired_pixels"], onboard_camera_pose(s, r["q"][-1]))
    p_best = project_points(p_WM, X_best, A)[0]
    frames = range(round(start * s.camera_rate_hz), round(r["t"][-1] * s.camera_rate_hz) + 1)
    mean = np.mean([pixel_noise(s.camera.seed, k, 0.5, (4, 2)) for k in frames], axis=0)
    X_fit, _ = best_camera_pose(p_WM, A, p_best - mean, X_best)  # true + mean = p_best
    error = project_points(p_WM, X_fit, A)[0] - desired_pixels(s)
    fitted = float(np.sqrt(np.mean(np.sum(error * error, axis=1))))
    assert abs(last - floor) > 1e-3  # the mean noise moves it off the floor
    assert abs(last - fitted) < 0.02 * abs(last - floor)


def discrete_state(simulator):
    """Every discrete state group of ``simulator``'s Context, end to end."""
    values = simulator.get_context().get_discrete_state()
    return np.concatenate([values.get_vector(i).CopyToVector()
                           for i in range(values.num_groups())])


def test_lockstep_times_every_run_and_its_slices_change_none():
    """``bench_sim.lockstep`` advances the runs by turns; each ends where a run advanced in
    one call ends, to the bit, so the ratio it times is of the same runs."""
    bench = benchmark("bench_sim")
    scenario = load_scenario(text="{duration: 1.0}")
    idle = load_scenario(text="{duration: 1.0, teacher: !Zooming {zoom_start: 2.0, "
                              "zoom_end: 2.0}}")
    walls, sims = bench.lockstep((scenario, idle), 1.0, slice_s=0.3)
    assert len(walls) == 2 and all(math.isfinite(w) and w > 0.0 for w in walls)
    alone = Simulator(build_diagram(scenario).diagram)
    alone.Initialize()
    alone.AdvanceTo(1.0)
    assert sims[0].get_context().get_time() == sims[1].get_context().get_time() == 1.0
    np.testing.assert_array_equal(discrete_state(sims[0]), discrete_state(alone))
    assert not np.array_equal(discrete_state(sims[0]), discrete_state(sims[1]))
