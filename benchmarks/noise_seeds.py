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

With ``--bound 4 6 8`` each noise level and mode also gets the row of a perfect averager that
starts at each of those times [s]: the camera held at the pose that best fits the run's desired
image, moved by the exact image Jacobian to cancel the plain mean of every current image's noise
since that time (the very draws of the run's on-board camera), with its error measured over the
same last 5 s. A controller that lands first and then averages cannot expect to end below it
(one draw can, as the sign of the error's cross term with the floor's falls); the lower the
time, the sooner the landing it assumes (docs/design.md section 10.7).

    python benchmarks/noise_seeds.py [--sigma 1 2] [--seeds 0-7] [--teach-frames 1]
                                     [--controllers default,ibvs] [--duration 25]
                                     [--bound 4 6 8] [--scenario_text YAML]
"""

import argparse
import warnings

import numpy as np

from tbz_drake.control.layout import pixel_interaction_matrix
from tbz_drake.evaluation import AT_LIMIT
from tbz_drake.scenario import load_scenario, merge_scenario
from tbz_drake.scene import (
    desired_pixels,
    marker_positions,
    onboard_camera_pose,
    teach_floor,
    true_image_errors,
)
from tbz_drake.schema import Tagged
from tbz_drake.simulation import simulate
from tbz_drake.systems.ideal_camera import pixel_noise
from tbz_drake.vision.camera import project_points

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


def noisy_run(mode, sigma, seed, frames, duration, controller, scenario_text=None):
    """``(scenario, results)`` of one run: ``mode`` (a key of :data:`TEACHERS`) with ``frames``
    teach frames, ideal cameras with ``sigma`` px of noise from ``seed``, ``controller`` (a key
    of :data:`CONTROLLERS`), ``duration`` s; ``scenario_text`` (YAML) is merged into every
    run's scenario before those (the calibration, say: every controller gets the same)."""
    data = {"teacher": Tagged(TEACHERS[mode], {"teach_frames": int(frames)}),
            "camera": Tagged("Ideal", {"noise_px": float(sigma), "seed": int(seed)}),
            "duration": float(duration)}
    s = load_scenario(text=CONTROLLERS[controller])
    if scenario_text:
        s = merge_scenario(s, scenario_text, "--scenario_text")
    s = merge_scenario(s, data, "noise_seeds.py")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return s, simulate(scenario=s)


def one_run(mode, sigma, seed, frames, duration, controller, bound=(), scenario_text=None):
    """``(steady px, floor px, converged, at a limit, a feature lost at some time)`` of one
    run (:func:`noisy_run`), and with ``bound`` (start times [s]) a sixth entry:
    :func:`perfect_averager`'s steady errors for them."""
    s, r = noisy_run(mode, sigma, seed, frames, duration, controller, scenario_text)
    t, q = np.asarray(r["t"]), np.asarray(r["q"])
    steady = float(np.sqrt((true_image_errors(s, q[t >= t[-1] - 5.0]) ** 2).mean()))
    kinematics = s.arm.kinematics()
    lower, upper = kinematics.lower, kinematics.upper
    at_limit = bool(np.any((q[-1] <= lower + AT_LIMIT) | (q[-1] >= upper - AT_LIMIT)))
    lost = "features_lost" in r["intervals"]
    row = (steady, r["truth"]["teach_floor_px"], bool(r["final"]["converged"]), at_limit, lost)
    return (*row, perfect_averager(s, r, bound)) if bound else row


def perfect_averager(scenario, results, starts_s, window_s=5.0):
    """The steady errors [px] (noise-free, RMS over the run's last ``window_s``, as
    :func:`one_run`'s) of a perfect averager that starts at each of ``starts_s`` [s], for the
    run ``results`` of ``scenario`` (ideal cameras): the camera at the pose ``X*`` that best fits
    the run's desired image (the teach floor's), displaced to first order by the plain mean of
    the on-board camera's noise since the start, projected on the exact image Jacobian's
    columns -- what servoing to the running mean of every current image would give with the
    true Jacobian and no landing left. The noise is the run's own draws
    (:func:`~tbz_drake.systems.ideal_camera.pixel_noise`)."""
    s, r = scenario, results
    t = np.asarray(r["t"], dtype=float)
    p_WM, A = marker_positions(s), s.A.matrix()
    q_end = np.asarray(r["q"])[-1]
    _, X_best = teach_floor(s, r["desired_pixels"], onboard_camera_pose(s, q_end))
    p_best, depths = project_points(p_WM, X_best, A)
    Q = np.linalg.qr(pixel_interaction_matrix(p_best, depths, A))[0]  # J's columns, orthonormal
    offset = (p_best - desired_pixels(s)).ravel()  # the floor's own error vector
    period = 1.0 / s.camera_rate_hz
    camera = s.camera
    last_frame = round(t[-1] / period)
    out = []
    for start in starts_s:
        frames = np.arange(round(start / period), last_frame + 1)
        noise = np.array([pixel_noise(camera.seed, k, camera.noise_px, p_best.shape).ravel()
                          for k in frames])
        means = np.cumsum(noise, axis=0) / np.arange(1, len(frames) + 1)[:, None]
        late = frames * period >= t[-1] - window_s
        error = offset - (means[late] @ Q) @ Q.T
        out.append(float(np.sqrt(np.mean(np.sum(error * error, axis=1) / len(p_best)))))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sigma", type=float, nargs="+", default=[1.0, 2.0])
    parser.add_argument("--seeds", default="0-7")
    parser.add_argument("--teach-frames", type=int, default=1)
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    parser.add_argument("--modes", default="tbs,tbz")
    parser.add_argument("--duration", type=float, default=25.0)
    parser.add_argument("--bound", type=float, nargs="*", default=[],
                        help="start times [s] of a perfect averager's rows (module docstring)")
    parser.add_argument("--scenario_text", default=None,
                        help="YAML merged into every run's scenario (every controller's alike)")
    args = parser.parse_args()
    if any(not 0.0 <= start < args.duration - 5.0 for start in args.bound):
        parser.error(f"--bound: start times must lie in [0, {args.duration - 5.0:g}) s "
                     f"(before the last 5 s of a {args.duration:g} s run), got {args.bound}")
    seeds = seeds_of(args.seeds)
    print(f"teach_frames {args.teach_frames}, seeds {args.seeds}, {args.duration:g} s runs; "
          "steady = noise-free image error RMS over the last 5 s [px]")
    print(f"{'sigma':>5s} {'mode':4s} {'controller':10s} {'steady per seed':48s} {'conv':>5s} "
          f"{'limit':>5s} {'median':>7s} {'mean':>7s} {'floor':>7s} {'/floor':>7s}", flush=True)
    for sigma in args.sigma:
        for mode in args.modes.split(","):
            bounds = None
            for controller in args.controllers.split(","):
                rows = [one_run(mode, sigma, seed, args.teach_frames, args.duration, controller,
                                bound=args.bound if bounds is None else (),
                                scenario_text=args.scenario_text)
                        for seed in seeds]
                if bounds is None:
                    bounds = np.array([row[5] for row in rows]).T if args.bound else []
                steady, floor, converged, limit, lost = (np.array(c) for c in zip(
                    *(row[:5] for row in rows), strict=True))
                per_seed = " / ".join(f"{x:.2f}" for x in steady)
                print(f"{sigma:5.2f} {mode:4s} {controller:10s} {per_seed:48s} "
                      f"{converged.sum():>2d}/{len(seeds):<2d} {limit.sum():>5d} "
                      f"{np.median(steady):7.3f} {steady.mean():7.3f} {floor.mean():7.3f} "
                      f"{steady.mean() / floor.mean():7.3f}", flush=True)
                if lost.any():
                    print(f"{'':21s} a feature lost at some time: seed(s) "
                          f"{', '.join(str(seeds[k]) for k in np.flatnonzero(lost))}",
                          flush=True)
            for start, steady in zip(args.bound, bounds, strict=True):
                per_seed = " / ".join(f"{x:.2f}" for x in steady)
                print(f"{sigma:5.2f} {mode:4s} {'from ' + f'{start:g} s':10s} {per_seed:48s} "
                      f"{'':5s} {'':5s} {np.median(steady):7.3f} {steady.mean():7.3f} "
                      f"{floor.mean():7.3f} {steady.mean() / floor.mean():7.3f}", flush=True)


if __name__ == "__main__":
    main()
