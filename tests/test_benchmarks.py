"""The benchmarks' own machinery, on runs of a second: a benchmark that cannot run measures
nothing. ``bench_sim.py`` records every call of a system's method during a run and replays the
calls alone; the replay must give what the run computed."""

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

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
