"""``tbz-drake station SCENARIO``: the process that stands in for the hardware of a scenario
with ``arm: !LcmIiwa`` and ``camera: !LcmImages`` (docs/hardware.md)."""

import time

from pydrake.systems.analysis import Simulator

from tbz_drake.simulation import Interrupted
from tbz_drake.station import build_station

#: [s] how long the station runs when no duration is given: until it is stopped.
FOREVER = 1e9


def _images(name, sent, dropped, late):
    return (f"{name.replace('_publisher', '')} {sent} sent, {dropped} dropped"
            + (f" ({late} not rendered in time)" if late else ""))


def run_station(*, scenario, duration=None, drop_fraction=0.0, seed=0, lcm=None, out=print):
    """Build the station for ``scenario`` and simulate it in real time for ``duration`` [s]
    (default: until SIGINT or SIGTERM). Prints one line when it is serving and one when it
    stops (``out``). Returns ``(counts, simulated_s, wall_s, stopped_by)``: what it exchanged
    (:meth:`~tbz_drake.station.StationDiagram.counts`), how far it ran, and the
    signal's name that stopped it (None when it ran its ``duration``)."""
    station = build_station(scenario, lcm=lcm, drop_fraction=drop_fraction, seed=seed)
    simulator = Simulator(station.diagram)
    simulator.set_target_realtime_rate(1.0)
    simulator.Initialize()
    arm, camera = scenario.arm, scenario.camera
    out(f"station: serving {arm.status_channel} at {arm.status_rate_hz:g} Hz and "
        f"{camera.onboard_channel}, {camera.teacher_channel} at {scenario.camera_rate_hz:g} Hz"
        f" on {arm.lcm_url}; listening to {arm.command_channel}"
        + (f"; dropping {drop_fraction:.0%} of the images" if drop_fraction else ""),
        flush=True)
    start = time.perf_counter()
    stopped_by = None
    try:
        simulator.AdvanceTo(FOREVER if duration is None else duration)
    except Interrupted as error:
        stopped_by = error.name
    wall = time.perf_counter() - start
    context = simulator.get_context()
    counts = station.counts(context)
    valid, ignored = counts["iiwa_command"]
    images = ", ".join(_images(name, *values) for name, values in counts.items()
                       if name != "iiwa_command")
    out(f"station: stopped{' by ' + stopped_by if stopped_by else ''} at "
        f"{context.get_time():.2f} s (real-time factor {context.get_time() / wall:.2f}); "
        f"commands {valid} taken, {ignored} ignored; {images}", flush=True)
    return counts, context.get_time(), wall, stopped_by
