"""Real-time factor of the teach-by-zooming diagram with ideal cameras.

Times a TBZ run (default 20 s of simulated time) and, as a peer measured in the same run, the
same diagram with the controllers' output held at zero (no desired image is ever recorded), so
the ratio shows what servoing adds. Each figure is the best of ``--repeats`` runs: the machine is
shared, and single runs vary by +-30%.

    python benchmarks/bench_sim.py [--duration 20] [--repeats 3]
"""

import argparse
import time

from pydrake.systems.analysis import Simulator

from tbz_drake.builder import build_diagram
from tbz_drake.scenario import Scenario


def wall_time(scenario):
    built = build_diagram(scenario)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    built.plant.SetPositions(built.plant.GetMyContextFromRoot(context), built.arm, scenario.q0)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(scenario.duration)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    tbz = Scenario(mode="tbz", duration=args.duration)
    # The peer: the desired image is never recorded, so the controllers output zero twist.
    idle = Scenario(mode="tbz", duration=args.duration, zoom_start=2 * args.duration,
                    zoom_end=2 * args.duration)
    rows = [("TBZ run, ideal cameras", min(wall_time(tbz) for _ in range(args.repeats))),
            ("same diagram, controllers idle",
             min(wall_time(idle) for _ in range(args.repeats)))]
    print(f"{'':34s} {'wall s':>8s} {'RTF':>7s} {'ratio':>7s}")
    for name, wall in rows:
        print(f"{name:34s} {wall:8.2f} {args.duration / wall:7.1f} {wall / rows[1][1]:7.2f}")
    print("target: RTF >= 20 for the TBZ run")


if __name__ == "__main__":
    main()
