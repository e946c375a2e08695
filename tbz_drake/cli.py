"""``tbz-drake``: run a scenario's diagram from the command line.

    tbz-drake run [SCENARIO.yaml] [--scenario_text YAML] [--out DIR]

Writes ``DIR/results.json`` (the same for the same scenario and seed) and ``DIR/timing.json``
(wall time, real-time factor). Exit status 0 when the run converged, 1 when it did not, 2 for bad
input or a machine that cannot run the scenario (one line on stderr naming the problem).
"""

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

from tbz_drake.geometry import pose_error
from tbz_drake.scenario import load_scenario


def _first_line(error):
    return " ".join(str(error).split())


def _load(args):
    try:
        return load_scenario(args.scenario, args.scenario_text)
    except (ValueError, OSError) as error:
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None


def _run(args):
    from tbz_drake.run import CalibrationWarning, run
    from tbz_drake.systems import RendererUnavailable

    scenario = _load(args)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibrationWarning)
            results = run(scenario=scenario)
    except ValueError as error:  # the scenario cannot start (tbz_drake.builder.check_geometry)
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None
    except (RendererUnavailable, ImportError) as error:
        # The machine cannot run this scenario (no renderer, no OpenCV for KLT).
        raise SystemExit(f"tbz-drake: {_first_line(error)}") from None
    for warning in caught:
        print(f"tbz-drake: warning: {_first_line(warning.message)}", file=sys.stderr)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.json"
    wall = results.pop("wall_time_s")
    rtf = scenario.duration / wall
    # results.json holds only what the scenario and seed determine; timing goes beside it.
    path.write_text(json.dumps(results))
    (out / "timing.json").write_text(json.dumps({"wall_time_s": wall,
                                                 "real_time_factor": rtf}))
    final = results["final"]
    print(f"converged: {final['converged']}  status: {final['status']}  ({final['reason']})")
    print(f"|e_w| = {np.linalg.norm(final['e_w']):.2e} rad   |e_v| = "
          f"{np.linalg.norm(final['e_v']):.2e}")
    print("pixel error per marker: "
          + " / ".join(f"{e:.3f}" for e in final["pixel_error"]) + " px   (realizability "
          f"residual {results['truth']['realizability_residual_px']:.3f} px RMS)")
    if "X_WC_teach" in results["truth"]:
        distance, angle = pose_error(np.array(final["X_WC"]),
                                     np.array(results["truth"]["X_WC_teach"]))
        print(f"distance to the teach pose: {1e3 * distance:.2f} mm, {np.degrees(angle):.3f} deg")
    for name, spans in results["intervals"].items():
        text = ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in spans)
        print(f"{name.replace('_', ' ')}: {text}")
    print(f"beta0 = {results['truth']['beta0']:.3f}   wall time {wall:.2f} s"
          f"   real-time factor {rtf:.1f}")
    print(f"wrote {path}")
    return 0 if final["converged"] else 1


def main(argv=None):
    parser = argparse.ArgumentParser(prog="tbz-drake", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run_parser = sub.add_parser("run", help="simulate a scenario and write results.json")
    run_parser.add_argument("scenario", nargs="?", help="scenario YAML (default: built-in TBZ)")
    run_parser.add_argument("--scenario_text", help="inline YAML overriding the file")
    run_parser.add_argument("--out", default="out", help="output directory (default: out)")
    args = parser.parse_args(argv)
    if args.scenario is not None and not Path(args.scenario).is_file():
        print(f"tbz-drake: no scenario file {args.scenario}", file=sys.stderr)
        return 2
    try:
        return _run(args)
    except SystemExit as exit_:
        if isinstance(exit_.code, str):
            print(exit_.code, file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
