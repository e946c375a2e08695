"""The adaptive depth (``depth: !AdaptiveDepth {}``) against fixed guesses of ``Z1*``.

For teach by showing and teach by zooming, runs the paper's controller (``--refine none``,
``refine: !NoRefine {}``) and the default (``--refine image``) with ``Z1_star_hat`` at the true
depth (the best fixed guess),
and at 0.5x and 2x of it, fixed and adaptive. Prints, for each run:

* ``t(|e_v|<1e-3)``: the time after which ``|e_v|`` stays below 1e-3 [s] (``inf`` if it never
  does: with the precision stage in teach by zooming, ``e_v`` ends at the realisability floor);
* ``t(1 px)``: the time after which the noise-free image error stays below 1 px RMS [s];
* the peak commanded ``|v_E|`` [m/s];
* each as a ratio to the fixed run with the true depth, in the same run of this script;
* the final estimate against the truth.

The issue's bar: adaptive at 0.5x and 2x, ``t(|e_v|<1e-3)`` no more than 1.1x and peak
``|v_E|`` no more than 1.1x the fixed true-depth run's.

    python benchmarks/adaptive_depth.py [--modes tbs,tbz] [--refine none,image]
"""

import argparse

import numpy as np

from tbz_drake.scenario import load_scenario
from tbz_drake.scene import desired_depth, true_image_errors
from tbz_drake.simulation import simulate


def settle_time(t, values, bound):
    """The time after which ``values`` stay below ``bound`` (inf if they end above it)."""
    above = np.flatnonzero(np.asarray(values) >= bound)
    if not len(above):
        return float(t[0])
    return float(t[above[-1] + 1]) if above[-1] + 1 < len(t) else float("inf")


TEACHERS = {"tbs": "!Showing {}", "tbz": "!Zooming {}"}
REFINE = {"none": "!NoRefine {}", "image": "!ImageRefine {}"}
DEPTH = {"fixed": "!FixedDepth {}", "adaptive": "!AdaptiveDepth {}"}


def measure(mode, refine, Z1_star_hat, depth_estimate):
    s = load_scenario(text=f"{{teacher: {TEACHERS[mode]}, Z1_star_hat: {float(Z1_star_hat)!r}, "
                           f"controller: !Tbz {{refine: {REFINE[refine]}, "
                           f"depth: {DEPTH[depth_estimate]}}}}}")
    r = simulate(scenario=s)
    t = np.asarray(r["t"])
    e_v = np.linalg.norm(np.asarray(r["e_v"]), axis=1)
    rms = np.sqrt((true_image_errors(s, np.asarray(r["q"])) ** 2).mean(axis=1))
    return {"t_ev": settle_time(t, e_v, 1e-3), "t_px": settle_time(t, rms, 1.0),
            "peak_v": float(np.linalg.norm(np.asarray(r["v_E"]), axis=1).max()),
            "z_end": float(r["z1_star_hat"][-1]) if "z1_star_hat" in r else float(Z1_star_hat),
            "converged": bool(r["final"]["converged"])}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", default="tbs,tbz")
    parser.add_argument("--refine", default="none,image")
    args = parser.parse_args()
    print(f"{'mode':<5}{'refine':<7}{'guess':>7}{'estimate':>10}{'t(e_v<1e-3)':>13}{'ratio':>7}"
          f"{'t(1 px)':>9}{'ratio':>7}{'peak |v_E|':>11}{'ratio':>7}{'Z1* end':>9}"
          f"{'conv':>6}")
    for mode in args.modes.split(","):
        truth = desired_depth(load_scenario(text=f"teacher: {TEACHERS[mode]}"))
        for refine in args.refine.split(","):
            ref = None
            for factor, how in ((1.0, "fixed"), (0.5, "fixed"), (2.0, "fixed"),
                                (0.5, "adaptive"), (2.0, "adaptive")):
                m = measure(mode, refine, factor * truth, how)
                ref = ref or m

                def ratio(key, m=m, ref=ref):
                    return m[key] / ref[key] if np.isfinite(ref[key]) and ref[key] > 0 else np.nan

                print(f"{mode:<5}{refine:<7}{factor:>6.1f}x{how:>10}{m['t_ev']:>13.2f}"
                      f"{ratio('t_ev'):>7.3f}{m['t_px']:>9.2f}{ratio('t_px'):>7.3f}"
                      f"{m['peak_v']:>11.3f}{ratio('peak_v'):>7.3f}{m['z_end']:>9.3f}"
                      f"{'yes' if m['converged'] else 'no':>6}", flush=True)
        print(f"  ({mode}: true Z1* = {truth:.4f} m)")


if __name__ == "__main__":
    main()
