"""Every controller under pixel noise, over several seeds: how often it converges, where it
ends, and how close it comes to the teach floor of its own runs (ideal cameras).

For each noise level, each mode (teach by showing and by zooming) and each controller -- the
default (TBZ with the precision stage), the paper's laws alone, IBVS, PBVS and HBVS -- runs the
seeds given, each with the same noisy pixels and the same desired image for every controller,
and prints one row: the steady image error of each seed (the noise-free image error, RMS over
the last 5 s, against the exact desired image), how many converged (the run's own verdict), how
many ended with a joint at its limit, the median and the mean steady error, the mean teach floor
(the noise-free error of the pose that best fits each run's recorded desired image, what a
perfect controller would reach) and the ratio of the two means. Under a row whose runs lost a
feature at some time (``features_lost`` for a while, whether or not the run recovered), a line
names their seeds.

    python benchmarks/noise_seeds.py [--sigma 1 2] [--seeds 0-7] [--teach-frames 1]
                                     [--controllers default,ibvs] [--duration 25]
"""

import argparse
import warnings

import numpy as np

from tbz_drake.evaluation import AT_LIMIT
from tbz_drake.scenario import load_scenario, merge_scenario
from tbz_drake.scene import true_image_errors
from tbz_drake.schema import Tagged
from tbz_drake.simulation import simulate

CONTROLLERS = {"default": "{}", "tbz_paper": "{controller: !Tbz {refine: !NoRefine {}}}",
               "ibvs": "{controller: !Ibvs {}}", "pbvs": "{controller: !Pbvs {}}",
               "hbvs": "{controller: !Hbvs {}}"}
TEACHERS = {"tbs": "Showing", "tbz": "Zooming"}


def seeds_of(text):
    """``0-7`` or ``3,5,8`` -> a list of seeds."""
    if "-" in text:
        first, last = text.split("-")
        return list(range(int(first), int(last) + 1))
    return [int(s) for s in text.split(",")]


def noisy_run(mode, sigma, seed, frames, duration, controller):
    """``(scenario, results)`` of one run: ``mode`` (a key of :data:`TEACHERS`) with ``frames``
    teach frames, ideal cameras with ``sigma`` px of noise from ``seed``, ``controller`` (a key
    of :data:`CONTROLLERS`), ``duration`` s."""
    data = {"teacher": Tagged(TEACHERS[mode], {"teach_frames": int(frames)}),
            "camera": Tagged("Ideal", {"noise_px": float(sigma), "seed": int(seed)}),
            "duration": float(duration)}
    s = merge_scenario(load_scenario(text=CONTROLLERS[controller]), data, "noise_seeds.py")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return s, simulate(scenario=s)


def one_run(mode, sigma, seed, frames, duration, controller):
    """``(steady px, floor px, converged, at a limit, a feature lost at some time)`` of one
    run."""
    s, r = noisy_run(mode, sigma, seed, frames, duration, controller)
    t, q = np.asarray(r["t"]), np.asarray(r["q"])
    steady = float(np.sqrt((true_image_errors(s, q[t >= t[-1] - 5.0]) ** 2).mean()))
    kinematics = s.arm.kinematics()
    lower, upper = kinematics.lower, kinematics.upper
    at_limit = bool(np.any((q[-1] <= lower + AT_LIMIT) | (q[-1] >= upper - AT_LIMIT)))
    lost = "features_lost" in r["intervals"]
    return steady, r["truth"]["teach_floor_px"], bool(r["final"]["converged"]), at_limit, lost


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sigma", type=float, nargs="+", default=[1.0, 2.0])
    parser.add_argument("--seeds", default="0-7")
    parser.add_argument("--teach-frames", type=int, default=1)
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    parser.add_argument("--modes", default="tbs,tbz")
    parser.add_argument("--duration", type=float, default=25.0)
    args = parser.parse_args()
    seeds = seeds_of(args.seeds)
    print(f"teach_frames {args.teach_frames}, seeds {args.seeds}, {args.duration:g} s runs; "
          "steady = noise-free image error RMS over the last 5 s [px]")
    print(f"{'sigma':>5s} {'mode':4s} {'controller':10s} {'steady per seed':48s} {'conv':>5s} "
          f"{'limit':>5s} {'median':>7s} {'mean':>7s} {'floor':>7s} {'/floor':>7s}", flush=True)
    for sigma in args.sigma:
        for mode in args.modes.split(","):
            for controller in args.controllers.split(","):
                rows = [one_run(mode, sigma, seed, args.teach_frames, args.duration, controller)
                        for seed in seeds]
                steady, floor, converged, limit, lost = (np.array(c)
                                                         for c in zip(*rows, strict=True))
                per_seed = " / ".join(f"{x:.2f}" for x in steady)
                print(f"{sigma:5.2f} {mode:4s} {controller:10s} {per_seed:48s} "
                      f"{converged.sum():>2d}/{len(seeds):<2d} {limit.sum():>5d} "
                      f"{np.median(steady):7.3f} {steady.mean():7.3f} {floor.mean():7.3f} "
                      f"{steady.mean() / floor.mean():7.3f}", flush=True)
                if lost.any():
                    print(f"{'':21s} a feature lost at some time: seed(s) "
                          f"{', '.join(str(seeds[k]) for k in np.flatnonzero(lost))}",
                          flush=True)


if __name__ == "__main__":
    main()
