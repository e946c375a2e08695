"""Sweep throughput against the number of local workers (1 and 2 on this machine).

Runs the same small sweep (teach by showing, 10 s runs, TBZ only) with 1 and with 2
spawn-started workers, and prints runs per minute and the speed-up over 1 worker, measured in
this one process.

    python benchmarks/bench_sweep.py [--runs 8] [--duration 10]
"""

import argparse
import time

from tbz_drake.app.sweep.execution import execute
from tbz_drake.app.sweep.sampling import SweepConfig, make_tasks


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--duration", type=float, default=10.0)
    args = parser.parse_args()
    config = SweepConfig(runs=args.runs, controllers=("tbz",), duration=args.duration)
    tasks = make_tasks("teacher: !Showing {}\n", config)
    print(f"{len(tasks)} runs of {args.duration:g} s simulated time")
    print(f"{'workers':>8s} {'wall s':>8s} {'runs/min':>9s} {'speed-up':>9s}")
    base = None
    for workers in (1, 2):
        start = time.perf_counter()
        rows = execute(tasks, workers=workers)
        wall = time.perf_counter() - start
        assert all(r["outcome"] == "ok" for r in rows), rows
        base = base or wall
        print(f"{workers:8d} {wall:8.1f} {60 * len(tasks) / wall:9.1f} {base / wall:9.2f}")


if __name__ == "__main__":
    main()
