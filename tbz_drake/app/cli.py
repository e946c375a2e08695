"""``tbz-drake``: run a scenario's diagram from the command line, or draw its picture.

::

    tbz-drake run [SCENARIO.yaml] [--scenario_text YAML] [--out DIR] [--meshcat]
                  [--camera ideal|rendered] [--no-replay] [--no-figures]
    tbz-drake diagram [SCENARIO.yaml] [--out FILE.svg]
    tbz-drake sweep SCENARIO.yaml --runs N --controllers tbz,ibvs,pbvs --workers K --out DIR
                    [--tilt DEG] [--depth REL] [--executor dask://HOST:PORT]
    tbz-drake station SCENARIO.yaml [--scenario_text YAML] [--drop_images FRACTION]
                      [--seed N] [--duration S]
    tbz-drake upgrade OLD_SCENARIO.yaml [--drop-unused]
    tbz-drake --version

(``sweep``'s options: :mod:`tbz_drake.app.sweep`.) Every command reads a scenario file and
``--scenario_text`` through the same deep merge (:func:`tbz_drake.scenario.load_scenario`).
``station`` stands in for the hardware of a scenario whose arm and cameras are behind LCM
(``arm: !LcmIiwa``, ``camera: !LcmImages``; docs/hardware.md): run it, then ``run`` the same
scenario in another process. ``upgrade`` prints a scenario of the old flat form
(``mode: tbs``, ``controller: ibvs``, ...) in the new one, with its type tags.

``run`` simulates the scenario (with no file, the default teach-by-zooming scenario, the
defaults of :class:`tbz_drake.scenario.Scenario`) and writes into DIR (default ``out``):

* ``results.json`` -- the same for the same scenario and seed -- and ``timing.json``;
* the figures of :mod:`tbz_drake.app.figures` (``fig2``-``fig7``, image trajectories, camera path);
* ``replay.html`` -- a self-contained Meshcat recording;
* ``diagram.svg`` (``diagram.dot`` without Graphviz);
* ``camera_views.png`` with rendered cameras.

Exit status 0 when the run converged, 1 when it did not, 2 for bad input or a machine that
cannot run the scenario (one line on stderr naming the problem), 3 when the link to an arm over
LCM failed during the run (the watchdog; what ran is written).
"""

import argparse
import importlib.metadata
import json
import logging
import signal
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from pydrake.geometry import StartMeshcat

import tbz_drake
from tbz_drake import schema
from tbz_drake.app.figures import write_figures
from tbz_drake.app.interrupt import Interrupted, interruptible
from tbz_drake.app.pictures import render_camera_views, write_diagram_picture
from tbz_drake.app.progress import SimulationProgress, SweepProgress
from tbz_drake.app.replay import write_replay
from tbz_drake.app.station import run_station
from tbz_drake.app.sweep.execution import dask_address, execute
from tbz_drake.app.sweep.sampling import SweepConfig, make_tasks
from tbz_drake.app.sweep.store import SweepStore, done_keys
from tbz_drake.app.sweep.summary import format_table, summarize
from tbz_drake.app.sweep.summary import write_outputs as write_sweep_outputs
from tbz_drake.arms import ARM_TYPES
from tbz_drake.arms.lcm_iiwa import LinkError
from tbz_drake.builder import build_diagram
from tbz_drake.cameras import CAMERA_TYPES
from tbz_drake.control.refine import STAGES
from tbz_drake.controllers import controller_variants
from tbz_drake.evaluation import CalibrationWarning
from tbz_drake.geometry import pose_error
from tbz_drake.legacy import old_keys, upgrade_report
from tbz_drake.provenance import provenance
from tbz_drake.scenario import dump_scenario, load_scenario, merge_scenario
from tbz_drake.scene import true_image_errors
from tbz_drake.simulation import simulate
from tbz_drake.systems import RendererUnavailable

#: ``--camera`` names -> camera model types.
CAMERA_NAMES = {cls.__name__.lower(): cls for cls in CAMERA_TYPES}
#: The exit status of a run that its diagram stopped early: the link to the arm failed (the
#: watchdog stopped it), or the camera's render process died.
LINK_FAILED = 3


def _first_line(error):
    return " ".join(str(error).split())


def _load(args):
    try:
        if args.scenario is not None and str(args.scenario).endswith(".json"):
            # A results.json: its provenance holds the resolved scenario it ran.
            recorded = json.loads(Path(args.scenario).read_text()).get("provenance", {})
            if "scenario_yaml" not in recorded:
                raise ValueError(f"{args.scenario}: no provenance.scenario_yaml to run again")
            scenario = load_scenario(text=recorded["scenario_yaml"])
            if args.scenario_text:
                scenario = merge_scenario(scenario, args.scenario_text)
        else:
            scenario = load_scenario(args.scenario, args.scenario_text)
        if getattr(args, "camera", None):
            tag = CAMERA_NAMES[args.camera].__name__
            scenario = merge_scenario(scenario, {"camera": schema.Tagged(tag, {})}, "--camera")
        return scenario
    except (ValueError, OSError) as error:
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None


def summary(results, scenario, wall):
    """The end-of-run table, as text."""
    final, truth = results["final"], results["truth"]
    rows = [("teacher", scenario.teacher.label), ("controller", scenario.controller.label),
            ("converged", f"{'yes' if final['converged'] else 'no'} ({final['reason']})"),
            ("final status", final["status"]),
            ("|e_w| at the end", f"{np.linalg.norm(final['e_w']):.2e} rad"),
            ("|e_v| at the end", f"{np.linalg.norm(final['e_v']):.2e}")]
    for k, error in enumerate(final["pixel_error"]):
        rows.append((f"pixel error, marker {k + 1}", f"{error:.3f} px"))
    rms = float(np.sqrt(np.mean(np.square(final["pixel_error"]))))
    best = truth["realizability_residual_px"]
    # The best is for the exact desired image; the run servoed to the recorded one, which
    # noise or a render's extraction can move. Compare like with like.
    exact = float(np.sqrt(np.mean(np.square(
        true_image_errors(scenario, np.asarray(results["q"])[-1:])))))
    ratio = f" ({exact / best:.3f} x the best)" if best > 1e-6 else ""
    if abs(exact - rms) < 5e-4:
        rows.append(("image error", f"{rms:.3f} px RMS{ratio}"))
    else:
        rows.append(("image error", f"{rms:.3f} px RMS against the recorded desired image"))
        rows.append(("exact image error", f"{exact:.3f} px RMS against the exact one{ratio}"))
    rows.append(("realizability residual", f"{best:.3f} px RMS (the best any pose can do)"))
    floor = truth.get("teach_floor_px")
    if floor is not None and floor > best + 1e-3:  # a noisy desired image
        expected = truth.get("teach_floor_predicted_px")
        rows.append(("teach floor", f"{floor:.3f} px RMS (the best with the recorded desired "
                                    "image" + (f"; {expected:.3f} expected for its noise"
                                               if expected else "") + ")"))
        rows.append(("image error / teach floor", f"{exact / floor:.3f}"))
    if "stage" in results:
        stage = np.asarray(results["stage"])
        image = stage == STAGES.index("image")
        since = (f"since {results['t'][int(np.argmax(image))]:.2f} s" if image.any()
                 else "never entered")
        rows.append(("precision stage", f"image law {since}"))
    if "z1_star_hat" in results:
        z, true = results["z1_star_hat"], truth["Z1_star"]
        rows.append(("Z1* estimate (adaptive)", f"{z[0]:.3f} -> {z[-1]:.3f} m (true {true:.3f} m,"
                                                f" {z[-1] / true - 1.0:+.1%})"))
    rows.append(("verdict (last second)", final.get("verdict", "")))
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
    scenario = _load(args)
    out = Path(args.out)
    meshcat = None
    if not scenario.arm.in_process:  # the controller holds no scene to show
        if args.meshcat:
            raise SystemExit("tbz-drake: --meshcat: an arm over LCM has no scene in the "
                             "controller to show")
        args.no_replay = True
    if args.meshcat or not args.no_replay:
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
    progress = SimulationProgress(scenario.duration)
    try:
        built = build_diagram(scenario, meshcat=meshcat)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibrationWarning)
            results = simulate(scenario, meshcat=meshcat, record=not args.no_replay,
                               realtime_rate=1.0 if args.meshcat else 0.0, monitor=progress,
                               built=built, command=args.command_line)
    except ValueError as error:  # the scenario cannot start (tbz_drake.builder.check_geometry)
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None
    except (RendererUnavailable, ImportError, LinkError) as error:
        # The machine cannot run this scenario (no renderer, no OpenCV for KLT, no arm).
        raise SystemExit(f"tbz-drake: {_first_line(error)}") from None
    finally:
        progress.finish()
    for warning in caught:
        print(f"tbz-drake: warning: {_first_line(warning.message)}", file=sys.stderr)
    written = write_outputs(results, scenario, out, meshcat=None if args.no_replay else meshcat,
                            figures=not args.no_figures, diagram=built.diagram)
    stopped = results["final"].get("interrupted")
    if stopped:
        print(f"tbz-drake: interrupted by {stopped} at {results['t'][-1]:.2f} of "
              f"{scenario.duration:g} s; wrote what ran into {out}/", file=sys.stderr)
        return 128 + int(signal.Signals[stopped])
    if results["final"].get("stopped"):
        print(f"tbz-drake: {results['final']['reason']}; wrote what ran into {out}/",
              file=sys.stderr)
        return LINK_FAILED
    print(summary(results, scenario, results["wall_time_s"]))
    print(f"wrote into {out}/: " + ", ".join(p.name for p in written))
    if args.meshcat and sys.stdin.isatty():
        input(f"Meshcat is still serving {meshcat.web_url()}; press Enter to exit. ")
    return 0 if results["final"]["converged"] else 1


def write_outputs(results, scenario, out, meshcat=None, figures=True, diagram=None):
    """Write everything a run produces into ``out``; returns the paths written.

    ``results`` is :func:`tbz_drake.simulation.simulate`'s dictionary (its ``wall_time_s`` goes to
    ``timing.json``, the rest to ``results.json``); ``meshcat`` a recorded instance for
    ``replay.html``; ``diagram`` the run's Diagram for ``diagram.svg`` (default: built again).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = dict(results)
    wall = results.pop("wall_time_s")
    written = [out / "results.json", out / "timing.json", out / "scenario.yaml"]
    written[0].write_text(json.dumps(results))
    if "provenance" in results:
        written[2].write_text(results["provenance"]["scenario_yaml"])
    else:
        written.pop()
    written[1].write_text(json.dumps({"wall_time_s": wall,
                                      "real_time_factor": scenario.duration / wall}))
    if figures:
        written += write_figures(results, scenario, out)
    if meshcat is not None:
        written.append(write_replay(meshcat, out / "replay.html"))
    if diagram is None:
        diagram = build_diagram(scenario).diagram
    picture, message = write_diagram_picture(diagram, out / "diagram.svg")
    written.append(picture)
    if message:
        print(f"tbz-drake: note: {message}", file=sys.stderr)
    if scenario.camera.renders and figures:
        q = np.asarray(results["q"])
        written.append(render_camera_views(scenario, q[0], q[-1], results["desired_pixels"],
                                           out / "camera_views.png"))
    return written


def _diagram(args):
    scenario = _load(args)
    if args.out:
        path = Path(args.out)
    elif args.scenario is None:
        path = Path("diagram.svg")
    else:
        path = Path(args.scenario).with_suffix(".svg")
    try:
        # An arm over LCM is drawn on a bus of this process, from its expected start.
        built = build_diagram(scenario, offline=True)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None
    written, message = write_diagram_picture(built.diagram, path)
    if message:
        print(f"tbz-drake: note: {message}", file=sys.stderr)
    print(f"wrote {written}")
    return 0


def _sweep(args):
    if args.resume:
        return _resume(args)
    if args.scenario is None:
        raise SystemExit("tbz-drake: sweep needs a scenario file (or --resume DIR)")
    scenario = _load(args)  # a clear one-line error for a bad file, before any worker starts
    if not scenario.arm.in_process:
        here = ", ".join(f"!{t.__name__}" for t in ARM_TYPES if t.in_process)
        raise SystemExit(f"tbz-drake: sweep: !{type(scenario.arm).__name__} is one arm, in real "
                         f"time, outside this process; sweep an arm simulated here (arm: {here})")
    variants = controller_variants()
    controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    bad = [c for c in controllers if c not in variants]
    if bad or not controllers:
        raise SystemExit(f"tbz-drake: --controllers: unknown controller {bad[0] if bad else ''!r}"
                         f"; choose from {', '.join(variants)}")
    if not 0 <= args.depth < 1:
        raise SystemExit(f"tbz-drake: --depth: must be from 0 to below 1, got {args.depth:g}")
    if args.tilt < 0 or args.tilt >= 90:
        raise SystemExit(f"tbz-drake: --tilt: must be from 0 to 90 deg, got {args.tilt:g}")
    if args.runs < 1 or args.workers < 1:
        raise SystemExit("tbz-drake: --runs and --workers must be at least 1")
    _check_executor(args)
    config = SweepConfig(runs=args.runs, controllers=controllers, focal=args.focal,
                         principal=args.principal, skew=args.skew, rotation=args.rotation,
                         start=args.start, seed=args.seed, tilt=args.tilt, depth=args.depth,
                         duration=args.duration, timeout_s=args.timeout)
    store = SweepStore(args.out)
    try:
        store.start(config, dump_scenario(scenario), provenance(scenario, args.command_line))
    except ValueError as error:
        raise SystemExit(f"tbz-drake: {_first_line(error)}") from None
    return _run_sweep(args, store, scenario, config, [])


def _check_executor(args):
    try:
        dask_address(args.executor)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: --executor: {error}") from None


#: What ``sweep --resume`` may be given: how to run the rest, never what to run.
RESUME_OPTIONS = ("--resume", "--workers", "--executor")


def _resume(args):
    given = [a.split("=")[0] for a in args.command_line[2:] if a.startswith("--")]
    extra = [a for a in given if a not in RESUME_OPTIONS]
    if args.scenario is not None or extra:
        raise SystemExit(f"tbz-drake: --resume: {extra[0] if extra else args.scenario} cannot "
                         f"be given with it (the sweep keeps its own); only --workers and "
                         f"--executor can")
    _check_executor(args)
    store = SweepStore(args.resume)
    try:
        config, scenario_yaml, _ = store.load()
        scenario = load_scenario(text=scenario_yaml)
    except (ValueError, OSError) as error:
        raise SystemExit(f"tbz-drake: --resume: {_first_line(error)}") from None
    args.out = args.resume
    return _run_sweep(args, store, scenario, config, store.rows())


def _run_sweep(args, store, scenario, config, finished):
    """Run the tasks of ``config`` that ``finished`` lacks, each row appended to ``store`` as it
    lands, then write the tables of every row."""
    start = time.perf_counter()
    try:
        tasks = make_tasks(scenario, config)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: bad sweep: {_first_line(error)}") from None
    done = done_keys(finished)
    pending = [t for t in tasks if (t["controller"], t["trial"]) not in done]
    progress = SweepProgress(len(pending))
    stopped = None
    try:
        execute(pending, workers=args.workers, executor=args.executor, progress=progress,
                on_row=lambda k, row: store.append(row))
    except Interrupted as error:
        stopped = error
    except (ImportError, ConnectionError) as error:  # the Dask cluster: before any trial ran
        raise SystemExit(f"tbz-drake: --executor: {_first_line(error)} (tbz-drake sweep "
                         f"--resume {store.out} --executor ... runs the sweep later)") from None
    finally:
        progress.finish()
    order = {(t["controller"], t["trial"]): k for k, t in enumerate(tasks)}
    rows = sorted(store.rows(), key=lambda r: order[(r["controller"], int(r["trial"]))])
    if not rows:
        if stopped is not None:
            print(f"tbz-drake: interrupted by {stopped.name} before any run finished",
                  file=sys.stderr)
            return stopped.exit_code
        raise SystemExit("tbz-drake: the sweep has no rows")
    summary = summarize(rows, config.controllers)
    written = write_sweep_outputs(rows, summary, store.out, teacher=scenario.teacher.label)
    if stopped is not None:
        print(f"tbz-drake: interrupted by {stopped.name}; {len(rows)} of {len(tasks)} runs are in "
              f"{store.rows_path} (tbz-drake sweep --resume {store.out} runs the rest)",
              file=sys.stderr)
        return stopped.exit_code
    print(f"{scenario.teacher.label}, {config.runs} trials per controller")
    print(format_table(summary))
    failed = [r for r in rows if r.get("outcome") != "ok"]
    for row in failed[:10]:
        print(f"  failed: {row['controller']} trial {row['trial']}: {row['reason']}")
    resumed = f" ({len(finished)} from before)" if finished else ""
    print(f"{len(rows)} runs{resumed}, {len(pending)} in {time.perf_counter() - start:.1f} s on "
          f"{args.executor or f'{args.workers} local worker(s)'}; wrote into {store.out}/: "
          + ", ".join(p.name for p in [store.manifest_path, store.rows_path, *written]))
    return 0


def _station(args):
    scenario = _load(args)
    if args.drop_images is not None and not 0.0 <= args.drop_images < 1.0:
        raise SystemExit(f"tbz-drake: --drop_images: must be from 0 to below 1, got "
                         f"{args.drop_images:g}")
    if args.duration is not None and not args.duration > 0:
        raise SystemExit(f"tbz-drake: --duration: must be positive, got {args.duration:g}")
    try:
        _, _, _, stopped_by = run_station(scenario=scenario, duration=args.duration,
                                          drop_fraction=args.drop_images or 0.0,
                                          seed=args.seed)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None
    except RendererUnavailable as error:
        raise SystemExit(f"tbz-drake: {_first_line(error)}") from None
    return 0 if stopped_by is None else 128 + int(signal.Signals[stopped_by])


def _upgrade(args):
    text = Path(args.scenario).read_text()
    try:
        data = schema.read_yaml(text, args.scenario)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None
    header = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        header.append(line)
    unused = {}
    if not old_keys(data):
        print(f"tbz-drake: note: {args.scenario} is already in the new form", file=sys.stderr)
        new_text = text.rstrip("\n")
    else:
        new, unused = upgrade_report(data)
        new_text = "\n".join([*header, schema.to_yaml(new)])
    try:
        load_scenario(text=new_text)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: bad scenario: {_first_line(error)}") from None
    print(new_text)
    for key, why in unused.items():
        shown = f"{key}: {schema.flow(data[key])}" if key in data else key
        print(f"tbz-drake: upgrade: {shown} has no place in the new form: {why}",
              file=sys.stderr)
    if unused and not args.drop_unused:
        print(f"tbz-drake: upgrade: {len(unused)} key(s) left out (above); check them, or "
              "pass --drop-unused to accept that", file=sys.stderr)
        return 1
    return 0


#: The top-level ``--help``: plain text, as a terminal shows it.
DESCRIPTION = """\
Teach-by-zooming visual servo control in Drake: run a scenario, draw its diagram, or sweep it
under calibration errors. A scenario is a YAML file of tbz_drake.scenario.Scenario's fields
(docs/scenarios.md lists every field); with no file, run uses the default teach by zooming."""

EPILOG = """\
examples:
  tbz-drake run --out out/demo                      the default teach-by-zooming run
  tbz-drake run diagrams/teach_by_showing.yaml      teach by showing
  tbz-drake run --scenario_text "{controller: !Ibvs {}}"
  tbz-drake diagram diagrams/teach_by_zooming.yaml  write diagrams/teach_by_zooming.svg
  tbz-drake sweep diagrams/teach_by_zooming.yaml --runs 20 --controllers tbz,ibvs

exit status: 0 when the run converged, 1 when it did not, 2 for bad input (one line on stderr),
3 when the link to an arm over LCM failed (the watchdog), 130 or 143 after Ctrl-C or SIGTERM
(what finished is on disk).
`tbz-drake COMMAND --help` describes each command's options."""


def _drake_version():
    try:
        return importlib.metadata.version("drake")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def build_parser():
    """The ``tbz-drake`` argument parser; every option's help names its meaning and values."""
    parser = argparse.ArgumentParser(prog="tbz-drake", description=DESCRIPTION, epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version",
                        version=f"tbz-drake {tbz_drake.__version__} (drake {_drake_version()})")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run_parser = sub.add_parser(
        "run", help="simulate a scenario and write its outputs",
        description="Simulate a scenario and write results.json, timing.json, scenario.yaml, "
                    "the figures, replay.html and diagram.svg into --out. Exit status 0 when "
                    "the run converged, 1 when it did not, 2 for bad input.")
    run_parser.add_argument("scenario", nargs="?",
                            help="scenario YAML, or a results.json to run again (default: the "
                                 "built-in teach by zooming)")
    run_parser.add_argument("--scenario_text", metavar="YAML",
                            help="inline YAML merged over the file, field by field, e.g. "
                                 "\"{duration: 10, camera: !Ideal {noise_px: 0.5}}\"")
    run_parser.add_argument("--out", default="out", metavar="DIR",
                            help="output folder (default: out)")
    run_parser.add_argument("--meshcat", action="store_true",
                            help="show the run live in Meshcat, paced to real time; prints the "
                                 "URL to open")
    run_parser.add_argument("--camera", choices=tuple(CAMERA_NAMES),
                            help="the camera model: " + ", ".join(CAMERA_NAMES) + " (default: "
                                 "the scenario's; its fields of that model are kept)")
    run_parser.add_argument("--no-replay", action="store_true",
                            help="skip replay.html (the Meshcat recording)")
    run_parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    diagram_parser = sub.add_parser(
        "diagram", help="write the picture of a scenario's Diagram",
        description="Build a scenario's Diagram and write its picture as SVG (Graphviz dot; "
                    "without it, the .dot text). The same scenario gives the same bytes.")
    diagram_parser.add_argument("scenario", nargs="?",
                                help="scenario YAML (default: the built-in teach by zooming)")
    diagram_parser.add_argument("--out", metavar="FILE.svg",
                                help="SVG path (default: beside the YAML, same name; without a "
                                     "scenario, diagram.svg here)")
    diagram_parser.set_defaults(scenario_text=None, camera=None)
    names = ", ".join(controller_variants())
    sweep_parser = sub.add_parser(
        "sweep", help="Monte-Carlo runs under calibration errors",
        description="Run a scenario many times, each trial under calibration errors drawn "
                    "uniformly within the bounds below, for each controller; print the "
                    "success table and write sweep.json, rows.jsonl (one row per finished "
                    "trial), the tables and the figures into --out. Trial k draws the same "
                    "errors for every controller.")
    sweep_parser.add_argument("scenario", nargs="?", help="scenario YAML (not with --resume)")
    sweep_parser.add_argument("--resume", metavar="DIR",
                              help="finish an interrupted sweep in DIR: run only its missing "
                                   "trials, with its own settings, then write its tables")
    sweep_parser.add_argument("--scenario_text", metavar="YAML",
                              help="inline YAML merged over the file, field by field")
    sweep_parser.add_argument("--runs", type=int, default=20, metavar="N",
                              help="trials per controller (default 20)")
    sweep_parser.add_argument("--controllers", default="tbz,ibvs,pbvs", metavar="NAMES",
                              help=f"comma-separated controller names, from: {names} "
                                   "(default tbz,ibvs,pbvs)")
    sweep_parser.add_argument("--workers", type=int, default=2, metavar="K",
                              help="local worker processes (default 2)")
    sweep_parser.add_argument("--executor", metavar="dask://HOST:PORT",
                              help="run the trials on this Dask scheduler instead of local "
                                   "workers")
    sweep_parser.add_argument("--out", default="out/sweep", metavar="DIR",
                              help="the sweep's folder (default: out/sweep); it must not hold "
                                   "another sweep's rows")
    sweep_parser.add_argument("--focal", type=float, default=0.2, metavar="REL",
                              help="relative focal error bound (default 0.2)")
    sweep_parser.add_argument("--principal", type=float, default=20.0, metavar="PX",
                              help="principal point error bound [px] (default 20)")
    sweep_parser.add_argument("--skew", type=float, default=0.02, metavar="RAD",
                              help="skew angle error bound [rad] (default 0.02)")
    sweep_parser.add_argument("--rotation", type=float, default=5.0, metavar="DEG",
                              help="camera-to-hand rotation error bound [deg] (default 5)")
    sweep_parser.add_argument("--start", type=float, default=0.1, metavar="RAD",
                              help="start joint offset bound [rad] (default 0.1)")
    sweep_parser.add_argument("--seed", type=int, default=0,
                              help="seed of the drawn errors; the same seed draws the same "
                                   "trials (default 0)")
    sweep_parser.add_argument("--tilt", type=float, default=0.0, metavar="DEG",
                              help="tilt the target by up to this, from 0 to below 90 [deg] "
                                   "(default 0)")
    sweep_parser.add_argument("--depth", type=float, default=0.0, metavar="REL",
                              help="draw Z1_star_hat off the true depth by a factor from "
                                   "1-REL to 1+REL, REL from 0 to below 1 (default 0: the "
                                   "scenario's)")
    sweep_parser.add_argument("--duration", type=float, metavar="S",
                              help="override the scenario's duration [s]")
    sweep_parser.add_argument("--timeout", type=float, default=300.0, metavar="S",
                              help="wall-clock limit of one run [s] (default 300)")
    sweep_parser.set_defaults(camera=None)
    station_parser = sub.add_parser(
        "station", help="stand in for the arm and cameras of a scenario over LCM",
        description="Simulate the arm, the target and both cameras (rendered) of a scenario "
                    "with arm: !LcmIiwa and camera: !LcmImages, in real time: take "
                    "lcmt_iiwa_command, publish lcmt_iiwa_status and the images as "
                    "lcmt_image_array. Then run the same scenario in another process. Runs "
                    "until Ctrl-C or SIGTERM unless --duration is given.")
    station_parser.add_argument("scenario", help="scenario YAML (arm: !LcmIiwa, camera: "
                                                 "!LcmImages)")
    station_parser.add_argument("--scenario_text", metavar="YAML",
                                help="inline YAML merged over the file, field by field")
    station_parser.add_argument("--drop_images", type=float, metavar="FRACTION",
                                help="drop this fraction of each camera's image messages, from "
                                     "0 to below 1 (default 0)")
    station_parser.add_argument("--seed", type=int, default=0,
                                help="which frames are dropped (default 0)")
    station_parser.add_argument("--duration", type=float, metavar="S",
                                help="stop after this much simulated time [s] (default: run "
                                     "until stopped)")
    station_parser.set_defaults(camera=None)
    upgrade_parser = sub.add_parser(
        "upgrade", help="print an old flat scenario file in the new typed form",
        description="Print a scenario of the old flat form (mode: tbs, controller: ibvs, ...) "
                    "in the typed form with its !Type tags; a new-form file is printed as it is. "
                    "A key the old form ignored for the choices made (q_teach in teach by "
                    "zooming, noise_px with a rendered camera, ...) is named on stderr with "
                    "why, and the command exits 1 unless --drop-unused is given.")
    upgrade_parser.add_argument("scenario", help="scenario YAML of the old form")
    upgrade_parser.add_argument(
        "--drop-unused", action="store_true",
        help="exit 0 even when keys that the old form ignored for the choices made are left "
             "out (each is named on stderr, with why, either way)")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    args.command_line = ["tbz-drake", *(sys.argv[1:] if argv is None else argv)]
    if args.scenario is not None and not Path(args.scenario).is_file():
        print(f"tbz-drake: no scenario file {args.scenario}", file=sys.stderr)
        return 2
    try:
        with interruptible():
            return {"run": _run, "diagram": _diagram, "sweep": _sweep, "station": _station,
                    "upgrade": _upgrade}[args.command](args)
    except Interrupted as stopped:
        print(f"tbz-drake: interrupted by {stopped.name}", file=sys.stderr)
        return stopped.exit_code
    except SystemExit as exit_:
        if isinstance(exit_.code, str):
            print(exit_.code, file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
