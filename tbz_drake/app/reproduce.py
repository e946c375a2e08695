"""Reproduce the paper's Section 6 experiment and measure its claims.

    python -m tbz_drake.app.reproduce [--out docs/reproduction]

Runs ``diagrams/paper_experiment.yaml`` (the paper's cameras, eq. (63)'s ``R_r_hat`` with the
true rotation 4 deg from it), writes its figures (Figs. 2-7), and prints:

* the measured exponential decay rates of ``|e_w|`` and ``|e_v|`` (least-squares slope of their
  logarithm from 0.5 s after the teach step until they reach 1e-8);
* ``beta0`` (eq. 48) and the rate Property 1 guarantees for ``|e_w|``, ``lambda_w mu beta0``
  (eq. 45, with the smallest ``mu`` of eq. 40);
* the peak control inputs (bounded: the paper's second claim);
* the same scenario in teach by showing (the third claim: the same controller applies).

docs/reproduction.md quotes this output.
"""

import argparse
from pathlib import Path

import numpy as np

from tbz_drake.app.figures import write_figures
from tbz_drake.control import predicted_rotation_rate
from tbz_drake.scenario import load_scenario
from tbz_drake.simulation import simulate

PAPER = Path(__file__).resolve().parents[2] / "diagrams" / "paper_experiment.yaml"


def decay_rate(t, series, start, floor=1e-8):
    """Least-squares slope of ``-log|series|`` over ``t >= start`` while ``|series| > floor``."""
    t = np.asarray(t)
    norm = np.linalg.norm(np.asarray(series), axis=1)
    keep = (t >= start) & (norm > floor)
    slope = np.polyfit(t[keep], np.log(norm[keep]), 1)[0]
    return float(-slope)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/reproduction")
    args = parser.parse_args(argv)
    s = load_scenario(PAPER)
    results = simulate(scenario=s)
    write_figures(results, s, args.out)
    t = np.asarray(results["t"])
    teach = results["intervals"]["waiting_for_desired_image"][0][1]
    truth = results["truth"]
    A, A_hat = np.asarray(truth["A"]), np.asarray(truth["A_hat"])
    R, R_hat = np.asarray(truth["X_EC"])[:3, :3], np.asarray(truth["X_EC_hat"])[:3, :3]
    rate_w = decay_rate(t, results["e_w"], teach + 0.5)
    rate_v = decay_rate(t, results["e_v"], teach + 0.5)
    bound = predicted_rotation_rate(A, A_hat, R, R_hat, s.controller.gains.lambda_w)
    final = results["final"]
    print(f"scenario {PAPER.name}: gains lambda_w = {s.controller.gains.lambda_w:g} 1/s, "
          f"k_n0 = {s.controller.gains.k_n0:g} m^2/s, k_n1 = {s.controller.gains.k_n1:g} 1/s, "
          f"k_n2 = {s.controller.gains.k_n2:g} 1/s")
    print(f"converged: {final['converged']} ({final['reason']}); |e_w| = "
          f"{np.linalg.norm(final['e_w']):.2e} rad, |e_v| = {np.linalg.norm(final['e_v']):.2e}"
          f" at {t[-1]:.0f} s")
    print("pixel errors " + " / ".join(f"{e:.3f}" for e in final["pixel_error"]) + " px")
    print(f"beta0 = {truth['beta0']:.4f}; Property 1 guarantees |e_w| decays at >= "
          f"{bound:.3f} 1/s; measured {rate_w:.3f} 1/s")
    print(f"|e_v| decays at {rate_v:.3f} 1/s (measured)")
    print(f"peak |w_E| = {np.linalg.norm(results['w_E'], axis=1).max():.3f} rad/s, peak |v_E| = "
          f"{np.linalg.norm(results['v_E'], axis=1).max():.3f} m/s")
    tbs = load_scenario(PAPER, text="{teacher: !Showing {}}")
    shown = simulate(scenario=tbs)
    print(f"teach by showing, same controller: converged {shown['final']['converged']}, "
          f"|e_w| decays at {decay_rate(shown['t'], shown['e_w'], 0.5):.3f} 1/s")
    print(f"figures in {args.out}/")


if __name__ == "__main__":
    main()
