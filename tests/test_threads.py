"""Two simulations of one diagram at the same time, each with its own Context, give what two runs
one after the other give: no system keeps its scratch outside the Context."""

import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context

from tbz_drake.builder import build_diagram
from tbz_drake.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = {
    "teach by zooming, the QP mapper": "{duration: 2.5, arm: !Simulated {mapper: !Qp {}}}",
    "teach by showing, the chain of systems, adaptive depth":
        "{teacher: !Showing {}, duration: 2.5, controller: !Tbz {structure: !Chain {},"
        " depth: !AdaptiveDepth {}}}",
    "the 6-joint arm from its model file": "{duration: 2.5}",
}


def run(built, duration):
    """The logged arm state and twist of one simulation of ``built`` in a fresh Context."""
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    _, series = built.logs(context)
    return np.column_stack([series["state"], series["w_E"], series["v_E"], series["pixels"]])


@pytest.mark.parametrize("name", SCENARIOS)
def test_two_simulations_in_two_threads_equal_two_in_turn(name):
    path = REPO / "diagrams" / "six_joint_arm.yaml" if "6-joint" in name else None
    scenario = load_scenario(path, SCENARIOS[name])
    built = build_diagram(scenario)
    in_turn = [run(built, scenario.duration) for _ in range(2)]
    np.testing.assert_array_equal(in_turn[0], in_turn[1])
    results = [None, None]

    def worker(k):
        results[k] = run(built, scenario.duration)

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)  # switch threads often, inside the systems' Python calls
    try:
        threads = [threading.Thread(target=worker, args=(k,)) for k in range(2)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        sys.setswitchinterval(interval)
    for result in results:
        assert result is not None and result.shape == in_turn[0].shape
        np.testing.assert_array_equal(result, in_turn[0])


def leaf_systems(system):
    """Every system of ``system``'s tree that has no subsystems."""
    subsystems = system.GetSystems() if hasattr(system, "GetSystems") else []
    if not subsystems:
        return [system]
    return [leaf for sub in subsystems for leaf in leaf_systems(sub)]


def fingerprint(value, depth=0):
    """What a simulation could change of a value a system holds, comparable with ``==``: a
    Context's state, an array's entries, a container's fingerprints; None for the rest."""
    if isinstance(value, Context):
        return ("context", value.get_time(), tuple(value.get_continuous_state_vector()
                                                  .CopyToVector()),
                tuple(tuple(value.get_discrete_state(k).get_value())
                      for k in range(value.num_discrete_state_groups())))
    if isinstance(value, np.ndarray):
        return ("array", value.shape, tuple(np.asarray(value, float).ravel()))
    if depth < 3 and isinstance(value, (list, tuple)):
        return tuple(fingerprint(v, depth + 1) for v in value)
    if depth < 3 and isinstance(value, dict):
        return tuple((k, fingerprint(v, depth + 1)) for k, v in value.items())
    if depth < 3 and hasattr(value, "__dict__") and type(value).__module__.startswith("tbz_"):
        return fingerprint(vars(value), depth + 1)
    return None


@pytest.mark.parametrize("name", SCENARIOS)
def test_no_system_changes_what_it_holds_while_simulating(name):
    """A system's memory is in the Context: what each of the package's systems holds (a plant
    context to compute in, arrays, its helpers' fields) is the same after a run."""
    path = REPO / "diagrams" / "six_joint_arm.yaml" if "6-joint" in name else None
    scenario = load_scenario(path, SCENARIOS[name])
    built = build_diagram(scenario)
    ours = [s for s in leaf_systems(built.diagram) if type(s).__module__.startswith("tbz_")]
    assert len(ours) >= 5
    before = {s.get_name(): fingerprint(vars(s)) for s in ours}
    run(built, 1.0)
    after = {s.get_name(): fingerprint(vars(s)) for s in ours}
    assert [k for k in before if before[k] != after[k]] == []
