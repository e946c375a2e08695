"""The station: a diagram that stands in for the hardware behind an arm and cameras over LCM
(``arm: !LcmIiwa``, ``camera: !LcmImages``), as Drake's ``hardware_sim.py`` stands in for a robot
(docs/hardware.md).

It is built from the scenario's own types: the arm's stand-in (``arm.stand_in()``, the
simulated arm) makes the scene, the arm adds the far end of its link (``arm.add_station_driver``:
for the iiwa, its command reader, the driver's position mode and its status), and the cameras add
theirs (``camera.add_station_cameras``: rendered with the camera's stand-in, their images
published, a fraction of them dropped if asked).
"""

import dataclasses
from dataclasses import dataclass, field

from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder

from tbz_drake.scene import check_geometry
from tbz_drake.systems.lcm_link import LcmDrain


def station_scenario(scenario):
    """The scenario the station simulates: ``scenario``'s with the arm and the camera model
    replaced by their stand-ins (for ``!LcmIiwa``, ``!Simulated`` at ``arm.q0`` with
    ``arm.time_step``; for ``!LcmImages``, ``!Rendered``). Raises ``ValueError`` for a
    scenario whose arm or cameras are not behind a link."""
    s = scenario.check()
    arm, camera = s.arm.stand_in(), s.camera.stand_in()
    if arm is None or camera is None:
        raise ValueError(f"arm: the station stands in for an arm over LCM; use arm: "
                         f"!LcmIiwa {{}} (and camera: !LcmImages {{}}), got "
                         f"!{type(s.arm).__name__}")
    return dataclasses.replace(s, arm=arm, camera=camera)


@dataclass
class StationDiagram:
    """The built station and handles to what its command line reports."""

    diagram: object
    scene: object
    """The stand-in's :class:`~tbz_drake.scene.Scene`."""
    lcm: object
    scenario: object
    """The scenario it simulates (:func:`station_scenario`)."""
    counters: dict = field(default_factory=dict)
    """Name -> what counts it: an output port, or a callable of the root context (a device
    outside the diagram): the arm's commands ``[taken, ignored]``, each camera's images
    ``[sent, dropped, late]``."""

    @property
    def plant(self):
        return self.scene.plant

    def counts(self, root_context):
        """``{name: [counts...]}`` of :attr:`counters`, now."""
        out = {}
        for name, counter in self.counters.items():
            values = (counter(root_context) if callable(counter) else counter.Eval(
                counter.get_system().GetMyContextFromRoot(root_context)))
            out[name] = [int(x) for x in values]
        return out


def build_station(scenario, lcm=None, drop_fraction=0.0, seed=0):
    """The station's Diagram for ``scenario`` (``arm: !LcmIiwa``, ``camera: !LcmImages``), on
    ``lcm`` (default a ``DrakeLcm`` on ``arm.lcm_url``), dropping ``drop_fraction`` of the
    image messages of each camera (the same frames for the same ``seed``). Returns a
    :class:`StationDiagram`. Raises ``ValueError`` for a scenario it cannot serve, and
    :class:`~tbz_drake.systems.RendererUnavailable` where the renderer cannot start."""
    link_arm, link_camera = scenario.arm, scenario.camera
    s = station_scenario(scenario)
    if not 0.0 <= drop_fraction < 1.0:
        raise ValueError(f"drop_fraction: must be from 0 to below 1, got {drop_fraction:g}")
    lcm = lcm if lcm is not None else DrakeLcm(link_arm.lcm_url)
    check_geometry(s)
    builder = DiagramBuilder()
    scene = s.arm.make_scene(builder, s)
    s.camera.prepare(scene.scene_graph)
    builder.AddNamedSystem("lcm", LcmDrain(lcm, s.arm.time_step))
    counters = dict(link_arm.add_station_driver(builder, scene, lcm))
    counters.update(link_camera.add_station_cameras(builder, scene, lcm, drop_fraction, seed))
    diagram = builder.Build()
    diagram.set_name("station")
    return StationDiagram(diagram, scene, lcm, s, counters)
