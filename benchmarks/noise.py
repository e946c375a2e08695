"""Steady-state image error of the closed loop under Gaussian pixel noise (ideal cameras).

For each sigma, runs teach by showing and teach by zooming with ``noise_px: sigma`` on both
cameras (the desired image is recorded from a noisy frame too), at the default rotation gain
and at a quarter of it, and prints the RMS over the
last 5 s of the noise-free image error (:func:`tbz_drake.app.run.true_image_errors`), as px and as a
multiple of sigma, against the same run without noise. tests/test_reliability.py asserts
the bound on a shorter run.

    python benchmarks/noise.py [--duration 20] [--seed 0]
"""

import argparse

import numpy as np

from tbz_drake.app.run import run
from tbz_drake.scene import true_image_errors
from tbz_drake.scenario import load_scenario


def steady_state(mode, sigma, duration, seed, lambda_w=1.0):
    s = load_scenario(text=f"{{mode: {mode}, noise_px: {sigma}, duration: {duration}, "
                           f"seed: {seed}, gains: {{lambda_w: {lambda_w}}}}}")
    results = run(scenario=s)
    t = np.asarray(results["t"])
    errors = true_image_errors(s, np.asarray(results["q"])[t >= duration - 5.0])
    return float(np.sqrt((errors ** 2).mean())), results["final"]["status"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"{'mode':6s} {'lambda_w':>9s} {'sigma px':>9s} {'image error RMS px':>19s} "
          f"{'/ sigma':>8s} {'status':>8s}")
    for mode in ("tbs", "tbz"):
        for lambda_w in (1.0, 0.25):
            for sigma in (0.0, 0.1, 0.5, 1.0):
                rms, status = steady_state(mode, sigma, args.duration, args.seed, lambda_w)
                ratio = f"{rms / sigma:8.2f}" if sigma else f"{'':8s}"
                print(f"{mode:6s} {lambda_w:9.2f} {sigma:9.1f} {rms:19.3f} {ratio} "
                      f"{status:>8s}")


if __name__ == "__main__":
    main()
