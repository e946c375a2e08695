"""The ``tbz-drake`` argument parser (:func:`build_parser`): its commands and options, every
option's help naming its meaning and values."""

import argparse
import importlib.metadata

import tbz_drake
from tbz_drake.app.commands import CAMERA_NAMES
from tbz_drake.controllers import controller_variants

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
