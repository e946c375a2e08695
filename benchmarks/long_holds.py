"""Long holds under pixel noise: whether the arm creeps along the directions the image barely
shows, over minutes (ideal cameras, the iiwa-like arm).

Each run (a mode, a seed, the default controller unless ``--controller`` says otherwise, one
teach frame) lasts ``--duration`` seconds (300). One row a run:

* ``limit``: the closest any joint comes to one of its position limits over the last 200 s
  [rad], and the joint;
* ``early`` and ``late``: the noise-free image error (the arm's true pose projected, against
  the exact desired image), RMS over 20-25 s and over the last 60 s [px], and ``late/early``.
  In a run shorter than 225 s (or 85 s) the last windows start at 25 s instead;
* ``verdict``: the run's own (converged or not).

A run is marked ``creeps`` when a joint comes within ``--limit-margin`` (0.1 rad) of a limit in
that window or ``late/early`` exceeds ``--growth`` (1.1): the targets of the issue "the default
is the best the project has". Runs go to ``--jobs`` worker processes.

    python benchmarks/long_holds.py [--sigma 2] [--seeds 0-7] [--modes tbs,tbz]
                                    [--duration 300] [--jobs 2]
"""

import argparse
import concurrent.futures

import numpy as np
from noise_seeds import CONTROLLERS, noisy_run, seeds_of

from tbz_drake.scene import true_image_errors

#: [s] the windows: the image error early (20-25 s) and late (the last 60 s); the joints over
#: the last 200 s (neither of the last two starting before the early one ends).
EARLY, LATE, JOINTS = (20.0, 25.0), 60.0, 200.0


def hold_run(mode, sigma, seed, duration, controller="default"):
    """One long run: ``{limit, joint, early, late, converged}`` (see the module)."""
    s, r = noisy_run(mode, sigma, seed, 1, duration, controller)
    t, q = np.asarray(r["t"]), np.asarray(r["q"])
    kinematics = s.arm.kinematics()
    after = max(EARLY[1], t[-1] - JOINTS)  # the joints' window, after the early one
    window = q[t >= after]
    room = np.minimum(window - kinematics.lower, kinematics.upper - window).min(axis=0)

    def rms(mask):
        e = true_image_errors(s, q[mask])
        return float(np.sqrt((e ** 2).mean())) if e.size else float("nan")

    return {"limit": float(room.min()), "joint": int(room.argmin()) + 1,
            "early": rms((t >= EARLY[0]) & (t <= EARLY[1])),
            "late": rms(t >= max(EARLY[1], t[-1] - LATE)),
            "converged": bool(r["final"]["converged"])}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sigma", type=float, default=2.0)
    parser.add_argument("--seeds", default="0-7")
    parser.add_argument("--modes", default="tbs,tbz")
    parser.add_argument("--controller", default="default", choices=sorted(CONTROLLERS))
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--limit-margin", type=float, default=0.1)
    parser.add_argument("--growth", type=float, default=1.1)
    args = parser.parse_args()
    if args.duration <= EARLY[1]:
        raise SystemExit(f"--duration: must be over {EARLY[1]:g} s (the early window ends "
                         "there)")
    runs = [(mode, seed) for mode in args.modes.split(",") for seed in seeds_of(args.seeds)]
    with concurrent.futures.ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(hold_run, *zip(*[(m, args.sigma, s, args.duration,
                                                   args.controller) for m, s in runs],
                                               strict=True)))
    joints = max(EARLY[1], args.duration - JOINTS)
    late = max(EARLY[1], args.duration - LATE)
    print(f"{args.controller}, {args.sigma:g} px, {args.duration:g} s runs")
    print(f"limit: the closest any joint comes to a limit over {joints:g}-{args.duration:g} s "
          "[rad]")
    print(f"early / late: the noise-free image error, RMS over {EARLY[0]:g}-{EARLY[1]:g} s / "
          f"{late:g}-{args.duration:g} s [px]")
    print(f"{'mode':4s} {'seed':>4s} {'limit':>7s} {'joint':>5s} {'early':>7s} {'late':>7s} "
          f"{'late/early':>10s} {'verdict':>13s}")
    creeping = 0
    for (mode, seed), r in zip(runs, results, strict=True):
        growth = r["late"] / r["early"]
        creeps = r["limit"] < args.limit_margin or growth > args.growth
        creeping += creeps
        print(f"{mode:4s} {seed:4d} {r['limit']:7.3f} {r['joint']:5d} {r['early']:7.3f} "
              f"{r['late']:7.3f} {growth:10.3f} "
              f"{'converged' if r['converged'] else 'not converged':>13s}"
              + ("  creeps" if creeps else ""))
    print(f"{creeping} of {len(runs)} runs creep (a joint within {args.limit_margin:g} rad of "
          f"a limit, or late/early over {args.growth:g})")


if __name__ == "__main__":
    main()
