"""``tbz-drake``: run a scenario's diagram from the command line, or draw its picture.

    tbz-drake run [SCENARIO.yaml] [--scenario_text YAML] [--out DIR] [--meshcat]
                  [--camera ideal|rendered] [--no-replay] [--no-figures]
    tbz-drake diagram SCENARIO.yaml [--out FILE.svg]

``run`` simulates the scenario (with no file, the default teach-by-zooming scenario, the
defaults of :class:`tbz_drake.scenario.Scenario`) and writes into DIR (default ``out``):

* ``results.json`` -- the same for the same scenario and seed -- and ``timing.json``;
* the figures of :mod:`tbz_drake.figures` (``fig2``-``fig7``, image trajectories, camera path);
* ``replay.html`` -- a self-contained Meshcat recording;
* ``diagram.svg`` (``diagram.dot`` without Graphviz);
* ``camera_views.png`` with rendered cameras.

Exit status 0 when the run converged, 1 when it did not, 2 for bad input or a machine that
cannot run the scenario (one line on stderr naming the problem).
"""

import argparse
import json
import logging
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from tbz_drake.geometry import pose_error
from tbz_drake.scenario import load_scenario


def _first_line(error):
    return " ".join(str(error).split())


def _load(args):
    try:
        scenario = load_scenario(args.scenario, args.scenario_text)
        if getattr(args, "camera", None):
            scenario.camera = args.camera
            scenario.check()
        return scenario
    except (ValueError, OSError) as error:
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None


class ProgressBar:
    """A simulator monitor that shows simulated time on stderr: redrawn in place on a
    terminal, a line every quarter otherwise."""

    def __init__(self, duration, stream=None, width=30):
        self.duration = float(duration)
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self.tty = self.stream.isatty()
        self._last_wall = 0.0
        self._last_quarter = -1

    def __call__(self, context):
        t = context.get_time()
        fraction = min(1.0, t / self.duration) if self.duration > 0 else 1.0
        now = time.perf_counter()
        if self.tty:
            if now - self._last_wall > 0.1 or fraction >= 1.0:
                self._last_wall = now
                filled = int(round(fraction * self.width))
                bar = "#" * filled + "-" * (self.width - filled)
                self.stream.write(f"\r  simulating [{bar}] {t:6.2f} / {self.duration:.2f} s")
                self.stream.flush()
        else:
            quarter = int(fraction * 4)
            if quarter > self._last_quarter:
                self._last_quarter = quarter
                self.stream.write(f"  simulated {t:.2f} / {self.duration:.2f} s\n")
                self.stream.flush()
        return None  # continue

    def finish(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def summary(results, scenario, wall):
    """The end-of-run table, as text."""
    final, truth = results["final"], results["truth"]
    rows = [("converged", f"{'yes' if final['converged'] else 'no'} ({final['reason']})"),
            ("final status", final["status"]),
            ("|e_w| at the end", f"{np.linalg.norm(final['e_w']):.2e} rad"),
            ("|e_v| at the end", f"{np.linalg.norm(final['e_v']):.2e}")]
    for k, error in enumerate(final["pixel_error"]):
        rows.append((f"pixel error, marker {k + 1}", f"{error:.3f} px"))
    rows.append(("realizability residual", f"{truth['realizability_residual_px']:.3f} px RMS"))
    if "X_WC_teach" in truth:
        distance, angle = pose_error(np.array(final["X_WC"]), np.array(truth["X_WC_teach"]))
        rows.append(("distance to the teach pose",
                     f"{1e3 * distance:.2f} mm, {np.degrees(angle):.3f} deg"))
    for name, spans in results["intervals"].items():
        rows.append((name.replace("_", " "),
                     ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in spans)))
    rows += [("beta0", f"{truth['beta0']:.3f}"), ("wall time", f"{wall:.2f} s"),
             ("real-time factor", f"{scenario.duration / wall:.1f}")]
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"  {name:<{width}}  {value}" for name, value in rows)


def _run(args):
    from tbz_drake.run import CalibrationWarning, run
    from tbz_drake.systems import RendererUnavailable

    scenario = _load(args)
    out = Path(args.out)
    meshcat = None
    if args.meshcat or not args.no_replay:
        from pydrake.geometry import StartMeshcat

        drake_log = logging.getLogger("drake")
        level = drake_log.level
        drake_log.setLevel(logging.WARNING)  # we print the URL ourselves when it matters
        try:
            meshcat = StartMeshcat()
        finally:
            drake_log.setLevel(level)
        meshcat.SetCameraPose([1.5, -1.1, 1.1], [0.45, 0.0, 0.35])  # the arm and both cameras
        if args.meshcat:
            print(f"Meshcat: open {meshcat.web_url()} to watch the run live")
    progress = ProgressBar(scenario.duration)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibrationWarning)
            results = run(scenario=scenario, meshcat=meshcat, record=not args.no_replay,
                          realtime_rate=1.0 if args.meshcat else 0.0, monitor=progress)
    except ValueError as error:  # the scenario cannot start (tbz_drake.builder.check_geometry)
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None
    except (RendererUnavailable, ImportError) as error:
        # The machine cannot run this scenario (no renderer, no OpenCV for KLT).
        raise SystemExit(f"tbz-drake: {_first_line(error)}") from None
    finally:
        progress.finish()
    for warning in caught:
        print(f"tbz-drake: warning: {_first_line(warning.message)}", file=sys.stderr)
    written = write_outputs(results, scenario, out, meshcat=None if args.no_replay else meshcat,
                            figures=not args.no_figures)
    print(summary(results, scenario, results["wall_time_s"]))
    print(f"wrote into {out}/: " + ", ".join(p.name for p in written))
    if args.meshcat and sys.stdin.isatty():
        input(f"Meshcat is still serving {meshcat.web_url()}; press Enter to exit. ")
    return 0 if results["final"]["converged"] else 1


def write_outputs(results, scenario, out, meshcat=None, figures=True):
    """Write everything a run produces into ``out``; returns the paths written.

    ``results`` is :func:`tbz_drake.run.run`'s dictionary (its ``wall_time_s`` goes to
    ``timing.json``, the rest to ``results.json``); ``meshcat`` a recorded instance for
    ``replay.html``.
    """
    from tbz_drake.builder import build_diagram
    from tbz_drake.figures import write_figures
    from tbz_drake.pictures import render_camera_views, write_diagram_picture
    from tbz_drake.replay import write_replay

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = dict(results)
    wall = results.pop("wall_time_s")
    written = [out / "results.json", out / "timing.json"]
    written[0].write_text(json.dumps(results))
    written[1].write_text(json.dumps({"wall_time_s": wall,
                                      "real_time_factor": scenario.duration / wall}))
    if figures:
        written += write_figures(results, scenario, out)
    if meshcat is not None:
        written.append(write_replay(meshcat, out / "replay.html"))
    picture, message = write_diagram_picture(build_diagram(scenario).diagram,
                                             out / "diagram.svg")
    written.append(picture)
    if message:
        print(f"tbz-drake: note: {message}", file=sys.stderr)
    if scenario.camera == "rendered" and figures:
        q = np.asarray(results["q"])
        written.append(render_camera_views(scenario, q[0], q[-1], results["desired_pixels"],
                                           out / "camera_views.png"))
    return written


def _diagram(args):
    from tbz_drake.builder import build_diagram
    from tbz_drake.pictures import write_diagram_picture

    scenario = _load(args)
    path = Path(args.out) if args.out else Path(args.scenario).with_suffix(".svg")
    try:
        built = build_diagram(scenario)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None
    written, message = write_diagram_picture(built.diagram, path)
    if message:
        print(f"tbz-drake: note: {message}", file=sys.stderr)
    print(f"wrote {written}")
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog="tbz-drake", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run_parser = sub.add_parser("run", help="simulate a scenario and write its outputs")
    run_parser.add_argument("scenario", nargs="?",
                            help="scenario YAML (default: the built-in teach by zooming)")
    run_parser.add_argument("--scenario_text", help="inline YAML overriding the file")
    run_parser.add_argument("--out", default="out", help="output directory (default: out)")
    run_parser.add_argument("--meshcat", action="store_true",
                            help="show the run live in Meshcat (paced to real time)")
    run_parser.add_argument("--camera", choices=("ideal", "rendered"),
                            help="override the scenario's camera")
    run_parser.add_argument("--no-replay", action="store_true", help="skip replay.html")
    run_parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    diagram_parser = sub.add_parser("diagram", help="write the picture of a scenario's Diagram")
    diagram_parser.add_argument("scenario", help="scenario YAML")
    diagram_parser.add_argument("--out", help="SVG path (default: beside the YAML)")
    diagram_parser.set_defaults(scenario_text=None, camera=None)
    args = parser.parse_args(argv)
    if args.scenario is not None and not Path(args.scenario).is_file():
        print(f"tbz-drake: no scenario file {args.scenario}", file=sys.stderr)
        return 2
    try:
        return _run(args) if args.command == "run" else _diagram(args)
    except SystemExit as exit_:
        if isinstance(exit_.code, str):
            print(exit_.code, file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
