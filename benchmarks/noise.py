"""Steady-state image error of every controller under Gaussian pixel noise (ideal cameras).

For teach by showing and teach by zooming, runs each controller -- the default (TBZ with the
precision stage), the paper's controller alone (``refine: !NoRefine {}``), IBVS, PBVS and
HBVS -- with ``camera: !Ideal {noise_px: sigma}`` on both cameras (the desired image is
recorded from a noisy
frame too), on the same seed, and prints the RMS over the last 5 s of the noise-free image error
(:func:`tbz_drake.scene.true_image_errors`), as px and as a multiple of sigma, and each
controller's ratio to IBVS's in the same run. The issue's bar: the default's ratio <= 1.0 at
0.5 px in both modes. tests/test_reliability.py checks the comparison on a shorter run.

With ``--features 4 16 64`` it repeats the table for targets of that many features: the
default 4 markers, and square grids of 16 and 64 over the same 12 cm of the plate (ideal
cameras), to show how the noise band falls with the feature count.

    python benchmarks/noise.py [--duration 25] [--seed 3] [--sigma 0.5] [--features 4 16 64]
"""

import argparse

import numpy as np

from tbz_drake.scenario import load_scenario, merge_scenario
from tbz_drake.scene import true_image_errors
from tbz_drake.schema import Tagged
from tbz_drake.simulation import simulate

CONTROLLERS = {"default": "{}", "tbz_paper": "{controller: !Tbz {refine: !NoRefine {}}}",
               "ibvs": "{controller: !Ibvs {}}", "pbvs": "{controller: !Pbvs {}}",
               "hbvs": "{controller: !Hbvs {}}"}
TEACHERS = {"tbs": "Showing", "tbz": "Zooming"}


def grid(count):
    """``markers_T`` for ``count`` features: the default 4, or a square grid over +-6 cm."""
    if count == 4:
        return None
    side = round(np.sqrt(count))
    if side * side != count:
        raise SystemExit(f"noise.py: --features: {count} is not 4 or a square")
    g = np.linspace(-0.06, 0.06, side)
    return [[float(x), float(y), 0.0] for y in g for x in g]


def steady_state(mode, sigma, duration, seed, overrides="{}", features=4):
    """RMS [px] over the last 5 s of the noise-free image error, and the final status."""
    data = {"teacher": Tagged(TEACHERS[mode], {}), "duration": float(duration),
            "camera": Tagged("Ideal", {"noise_px": float(sigma), "seed": int(seed)})}
    if grid(features) is not None:
        data["target"] = Tagged("Points", {"markers_T": grid(features)})
    s = merge_scenario(load_scenario(text=overrides), data, "noise.py")
    results = simulate(scenario=s)
    t = np.asarray(results["t"])
    errors = true_image_errors(s, np.asarray(results["q"])[t >= duration - 5.0])
    return float(np.sqrt((errors ** 2).mean())), results["final"]["status"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=25.0)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--sigma", type=float, nargs="+", default=[0.5])
    parser.add_argument("--features", type=int, nargs="+", default=[4])
    args = parser.parse_args()
    print(f"{'mode':5s} {'N':>3s} {'sigma px':>8s} {'controller':>10s} {'steady RMS px':>14s} "
          f"{'/ sigma':>8s} {'/ IBVS':>7s} {'status':>8s}", flush=True)
    for mode in ("tbs", "tbz"):
        for count in args.features:
            for sigma in args.sigma:
                rows = {name: steady_state(mode, sigma, args.duration, args.seed, text, count)
                        for name, text in CONTROLLERS.items()}
                ibvs = rows["ibvs"][0]
                for name, (rms, status) in rows.items():
                    print(f"{mode:5s} {count:3d} {sigma:8.2f} {name:>10s} {rms:14.3f} "
                          f"{rms / sigma:8.2f} {rms / ibvs:7.2f} {status:>8s}", flush=True)


if __name__ == "__main__":
    main()
