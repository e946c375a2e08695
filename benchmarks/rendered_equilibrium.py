"""Where rendered-camera runs end, against ideal cameras and the teach pose.

For teach by zooming, the distance between the final camera pose of a rendered run and of the
ideal-camera run of the same scenario; for teach by showing, the distance to the teach pose;
each at ``supersample`` 1 and 2, with the wall time, for the default controller (the precision
stage) or, with ``--refine none``, the paper's (``refine: !NoRefine {}``).
tests/test_rendered_runs.py asserts the 2 mm / 0.2 deg bounds on shorter runs.

    python benchmarks/rendered_equilibrium.py [--duration 20] [--refine image|none]
"""

import argparse

import numpy as np

from tbz_drake.geometry import pose_error
from tbz_drake.scenario import load_scenario
from tbz_drake.simulation import simulate


def final(text):
    results = simulate(scenario=load_scenario(text=text))
    return np.array(results["final"]["X_WC"]), results


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--refine", choices=("image", "none"), default="image")
    args = parser.parse_args()
    refine = "!ImageRefine {}" if args.refine == "image" else "!NoRefine {}"
    d = f"{args.duration}, controller: !Tbz {{refine: {refine}}}"
    ideal_tbz, _ = final(f"{{duration: {d}}}")
    print(f"{'run':44s} {'against':18s} {'mm':>7s} {'deg':>7s} {'wall s':>7s}")
    for mode, teacher in (("tbz", "!Zooming {}"), ("tbs", "!Showing {}")):
        for supersample in (1, 2):
            X, results = final(f"{{teacher: {teacher}, duration: {d}, "
                               f"camera: !Rendered {{supersample: {supersample}}}}}")
            if mode == "tbz":
                reference, against = ideal_tbz, "ideal-camera run"
            else:
                reference, against = np.array(results["truth"]["X_WC_teach"]), "teach pose"
            distance, angle = pose_error(X, reference)
            print(f"{mode.upper()} rendered, supersample {supersample}, {args.duration:g} s"
                  .ljust(44)
                  + f" {against:18s} {1e3 * distance:7.2f} {np.degrees(angle):7.3f} "
                  f"{results['wall_time_s']:7.1f}")


if __name__ == "__main__":
    main()
