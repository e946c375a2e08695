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

import sys
from pathlib import Path

from tbz_drake.app.commands import diagram_command, run_command, station_command, upgrade_command
from tbz_drake.app.interrupt import Interrupted, interruptible
from tbz_drake.app.parser import build_parser
from tbz_drake.app.sweep.command import sweep_command

__all__ = ["build_parser", "main"]


def main(argv=None):
    args = build_parser().parse_args(argv)
    args.command_line = ["tbz-drake", *(sys.argv[1:] if argv is None else argv)]
    if args.scenario is not None and not Path(args.scenario).is_file():
        print(f"tbz-drake: no scenario file {args.scenario}", file=sys.stderr)
        return 2
    try:
        with interruptible():
            return {"run": run_command, "diagram": diagram_command, "sweep": sweep_command,
                    "station": station_command, "upgrade": upgrade_command}[args.command](args)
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
