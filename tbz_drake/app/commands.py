"""The command line's handlers of ``run``, ``diagram``, ``station`` and ``upgrade``, and what every
command shares: reading the scenario its arguments name (:func:`load_args`) and the one-line
errors (:func:`first_line`). The parser is :mod:`tbz_drake.app.parser`; ``sweep``'s handler is
:mod:`tbz_drake.app.sweep.command`; what a run writes is :mod:`tbz_drake.app.outputs`."""

import json
import logging
import signal
import sys
import warnings
from pathlib import Path

from pydrake.geometry import StartMeshcat

from tbz_drake import schema
from tbz_drake.app.outputs import summary, write_outputs
from tbz_drake.app.pictures import write_diagram_picture
from tbz_drake.app.progress import SimulationProgress
from tbz_drake.app.station import run_station
from tbz_drake.arms.lcm_iiwa import LinkError
from tbz_drake.builder import build_diagram
from tbz_drake.cameras import CAMERA_TYPES
from tbz_drake.evaluation import CalibrationWarning
from tbz_drake.legacy import old_keys, upgrade_report
from tbz_drake.scenario import load_scenario, merge_scenario
from tbz_drake.simulation import simulate
from tbz_drake.systems import RendererUnavailable

#: ``--camera`` names -> camera model types.
CAMERA_NAMES = {cls.__name__.lower(): cls for cls in CAMERA_TYPES}


#: The exit status of a run that its diagram stopped early: the link to the arm failed (the
#: watchdog stopped it), or the camera's render process died.
LINK_FAILED = 3


def first_line(error):
    return " ".join(str(error).split())


def load_args(args):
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
        raise SystemExit(f"tbz-drake: bad scenario: {first_line(error)}") from None


def run_command(args):
    scenario = load_args(args)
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
        raise SystemExit(f"tbz-drake: bad scenario: {first_line(error)}") from None
    except (RendererUnavailable, ImportError, LinkError) as error:
        # The machine cannot run this scenario (no renderer, no OpenCV for KLT, no arm).
        raise SystemExit(f"tbz-drake: {first_line(error)}") from None
    finally:
        progress.finish()
    for warning in caught:
        print(f"tbz-drake: warning: {first_line(warning.message)}", file=sys.stderr)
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


def diagram_command(args):
    scenario = load_args(args)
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
        raise SystemExit(f"tbz-drake: bad scenario: {first_line(error)}") from None
    written, message = write_diagram_picture(built.diagram, path)
    if message:
        print(f"tbz-drake: note: {message}", file=sys.stderr)
    print(f"wrote {written}")
    return 0


def station_command(args):
    scenario = load_args(args)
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
        raise SystemExit(f"tbz-drake: bad scenario: {first_line(error)}") from None
    except RendererUnavailable as error:
        raise SystemExit(f"tbz-drake: {first_line(error)}") from None
    return 0 if stopped_by is None else 128 + int(signal.Signals[stopped_by])


def upgrade_command(args):
    text = Path(args.scenario).read_text()
    try:
        data = schema.read_yaml(text, args.scenario)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: bad scenario: {first_line(error)}") from None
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
        raise SystemExit(f"tbz-drake: bad scenario: {first_line(error)}") from None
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
