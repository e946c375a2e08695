"""``arm: !LcmIiwa {...}``: the arm behind LCM, spoken to as Drake's iiwa driver is
(docs/hardware.md).

Its scene holds no plant: only the bus and the measured start (:meth:`LcmIiwa.make_scene`,
which waits for the first status and refuses an arm far from ``q0``, :func:`wait_for_start`).
Its systems read the measured joints from ``lcmt_iiwa_status`` (Drake's
``IiwaStatusReceiver``, then :class:`~tbz_drake.systems.lcm_link.IiwaStatusReader`), map the
controller's twist to joint velocities and integrate them as the simulated arm does
(:mod:`tbz_drake.arms.chain`), and command joint positions (the driver's position mode) on
``lcmt_iiwa_command`` through :class:`~tbz_drake.systems.lcm_link.IiwaCommandWriter`, which
bounds every step by the velocity limits and holds when the status falls silent, and Drake's
``IiwaCommandSender``. The station
(:mod:`tbz_drake.station`) stands in for the hardware.
"""

import re
import time
from dataclasses import dataclass, field

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import IiwaStatusReceiver
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.lcm import LcmSubscriberSystem
from pydrake.systems.primitives import StateInterpolatorWithDiscreteDerivative

from tbz_drake.arms.base import ArmConfig, ArmSocket
from tbz_drake.arms.chain import (
    KD,
    KI,
    KP,
    Dls,
    MapperChoice,
    add_twist_to_arm,
    check_chain_fields,
    mapper_image_bounds,
)
from tbz_drake.arms.simulated import IIWA_Q0, IIWA_Q_TEACH, Simulated
from tbz_drake.config import check_channels
from tbz_drake.kinematics import iiwa_like
from tbz_drake.messages import status_positions
from tbz_drake.scene import Scene
from tbz_drake.systems.lcm_link import IiwaStatusReader, LcmDrain, add_command_writer
from tbz_drake.systems.lcm_station import IiwaCommandReader, add_status_publisher

#: LCM on this machine only: UDP multicast with ``ttl=0`` (never beyond the host), or ``memq``
#: (within one process).
LOCAL_URL = re.compile(r"^(memq://.*|udpm://(22[4-9]|23\d)(\.\d{1,3}){3}:\d{1,5}\?(.*&)?ttl=0(&.*)?)$")


class LinkError(RuntimeError):
    """The arm's link does not answer (no status within the time allowed)."""


def check_url(url, name):
    """Raise ``ValueError`` naming ``name`` unless ``url`` keeps LCM on this machine."""
    if not isinstance(url, str) or not LOCAL_URL.match(url):
        raise ValueError(f"{name}: must be memq://, or udpm:// to a multicast address with "
                         f"?ttl=0 so that no packet leaves this machine, got {url!r}")


@dataclass
class LcmIiwa(ArmConfig):
    """An iiwa (or the station that stands in for it, ``tbz-drake station``) behind LCM: the
    measured joints come on ``status_channel``, joint positions go on ``command_channel``."""

    q0: list[float] = field(default_factory=lambda: list(IIWA_Q0))
    """Where the scenario expects the arm to start [rad]: the controller refuses to start when
    the measured joints differ from it by more than ``start_tolerance`` (the station starts
    the arm here)."""
    start_tolerance: float = 0.05
    """[rad] the largest difference of a measured joint from ``q0`` at the start."""
    lcm_url: str = "udpm://239.241.129.92:20185?ttl=0"
    """The LCM bus: ``udpm://`` multicast with ``ttl=0`` (this machine only), or ``memq://``
    (one process)."""
    status_channel: str = "IIWA_STATUS"
    """The driver's ``lcmt_iiwa_status`` channel."""
    command_channel: str = "IIWA_COMMAND"
    """The driver's ``lcmt_iiwa_command`` channel."""
    status_rate_hz: float = 200.0
    """How often the station publishes the status [Hz] (the driver's default period is 5 ms)."""
    command_rate_hz: float = 200.0
    """How often the controller sends a command [Hz]; each moves a joint by at most its
    velocity limit over one period."""
    watchdog_s: float = 0.5
    """[s] with no new status for this long the controller commands the last measured joints
    (it holds) and stops, with one line naming the channel."""
    start_timeout_s: float = 10.0
    """[s] how long the controller waits for the first status before it gives up."""
    control_rate_hz: float = 30.0
    """Rate of the joint-velocity integrator whose positions the commands follow [Hz]."""
    time_step: float = 2e-3
    """The station's multibody time step [s] (the simulated hardware's)."""
    mapper: MapperChoice = field(default_factory=Dls)
    """From the twist to joint velocities, as for ``!Simulated``."""

    order = 3
    in_process = False
    behind_link = True

    def check(self, scenario, name="arm"):
        """Raise ``ValueError`` naming the first invalid field."""
        check_chain_fields(self, scenario, name)
        check_url(self.lcm_url, f"{name}.lcm_url")
        check_channels(self, "status_channel", "command_channel", name)
        for part, low, high in (("status_rate_hz", 1.0, 2000.0), ("command_rate_hz", 1.0, 2000.0),
                                ("watchdog_s", 0.01, 60.0), ("start_timeout_s", 0.1, 600.0),
                                ("start_tolerance", 1e-4, 1.0)):
            value = getattr(self, part)
            if not (np.isfinite(value) and low <= value <= high):
                raise ValueError(f"{name}.{part}: must be from {low:g} to {high:g}, got {value}")
        if self.watchdog_s < 2.0 / self.status_rate_hz:
            raise ValueError(f"{name}.watchdog_s: must be at least two status periods "
                             f"({2.0 / self.status_rate_hz:g} s), got {self.watchdog_s:g}")

    def kinematics(self):
        return iiwa_like()

    def default_teach(self):
        return list(IIWA_Q_TEACH)

    def stand_in(self):
        """The station's arm: ``!Simulated`` at ``q0`` with this arm's time step."""
        return Simulated(q0=list(self.q0), time_step=self.time_step,
                         control_rate_hz=self.control_rate_hz)

    def add_station_driver(self, builder, scene, lcm):
        """The far end of the link in a station (:mod:`tbz_drake.station`), on the stand-in's
        ``scene``: the commands from ``command_channel`` (:class:`~tbz_drake.systems.
        lcm_station.IiwaCommandReader`, which ignores and counts a command it cannot follow),
        the driver's position mode (Drake's ``StateInterpolatorWithDiscreteDerivative`` and
        ``InverseDynamicsController``: the commanded positions, differentiated, tracked; Drake's
        ``SimIiwaDriver`` bundles the same parts at twice the cost a simulated second, and the
        station must keep real time), and the status on ``status_channel`` (Drake's
        ``IiwaStatusSender``). Returns its counters ``{"iiwa_command": [taken, ignored]}``."""
        s = scene.scenario
        plant, arm = scene.plant, scene.arm
        n = plant.num_positions(arm)
        subscriber = builder.AddNamedSystem("iiwa_command_subscriber", LcmSubscriberSystem.Make(
            self.command_channel, lcmt_iiwa_command, lcm))
        command = builder.AddNamedSystem("iiwa_command", IiwaCommandReader(
            q_start=s.arm.start_positions(), period=s.arm.time_step))
        builder.Connect(subscriber.get_output_port(), command.get_input_port())
        # The commands' velocity over one camera frame: commands that arrive in bursts (the
        # render holds the station for part of a frame) would kick a derivative over one step.
        interpolator = builder.AddNamedSystem("desired_state",
                                              StateInterpolatorWithDiscreteDerivative(
                                                  n, 1.0 / s.camera_rate_hz,
                                                  suppress_initial_transient=True))
        builder.Connect(command.GetOutputPort("position"), interpolator.get_input_port())
        arm_controller = builder.AddNamedSystem("arm_controller", InverseDynamicsController(
            self.kinematics().plant, np.full(n, KP), np.full(n, KI), np.full(n, KD), False))
        builder.Connect(interpolator.get_output_port(),
                        arm_controller.get_input_port_desired_state())
        builder.Connect(scene.state, arm_controller.get_input_port_estimated_state())
        builder.Connect(arm_controller.get_output_port_control(),
                        plant.get_actuation_input_port(arm))
        add_status_publisher(builder, lcm=lcm, channel=self.status_channel, num_joints=n,
                             period=1.0 / self.status_rate_hz, state=scene.state,
                             position_commanded=command.GetOutputPort("position"),
                             torque_commanded=arm_controller.get_output_port_control())
        return {"iiwa_command": command.GetOutputPort("commands")}

    def make_scene(self, builder, scenario, lcm=None, start=None, offline=False):
        """The link's scene (:class:`~tbz_drake.scene.Scene` with no plant): the bus ``lcm``
        (default a ``DrakeLcm`` on ``lcm_url``) and the measured joints at the start
        (``start``, default :func:`wait_for_start`'s), and the
        :class:`~tbz_drake.systems.lcm_link.LcmDrain` that hands the bus's messages to the
        subscribers once a command period, just before each command is computed (no extra
        simulator steps, and a status at most one period old). ``offline`` builds it on a bus
        of this process (``memq://``) from ``q0``, waiting for nothing: to draw or inspect the
        diagram."""
        if offline:
            lcm, start = DrakeLcm("memq://"), self.start_positions()
        lcm = lcm if lcm is not None else DrakeLcm(self.lcm_url)
        if start is None:
            start = wait_for_start(lcm, self)
        builder.AddNamedSystem("lcm", LcmDrain(lcm, 1.0 / self.command_rate_hz))
        return Scene(scenario, None, None, None, lcm=lcm, start=np.asarray(start, dtype=float))

    def add_to(self, builder, scene):
        """The twist-to-position chain behind LCM: status subscriber -> ``IiwaStatusReceiver``
        -> :class:`~tbz_drake.systems.lcm_link.IiwaStatusReader` -> mapper -> integrator (from the
        measured start) -> :class:`~tbz_drake.systems.lcm_link.IiwaCommandWriter`. The socket's
        ``state`` is the measured ``[q, v]``, and it has the ``link``'s health."""
        link = scene
        kinematics = self.kinematics()
        control_plant = kinematics.plant
        subscriber = builder.AddNamedSystem("iiwa_status_subscriber", LcmSubscriberSystem.Make(
            self.status_channel, lcmt_iiwa_status, link.lcm, use_cpp_serializer=True))
        receiver = builder.AddNamedSystem("iiwa_status_receiver", IiwaStatusReceiver(
            len(link.start)))
        builder.Connect(subscriber.get_output_port(), receiver.get_input_port())
        reader = builder.AddNamedSystem("iiwa_status", IiwaStatusReader(link.start))
        for name in ("position_measured", "velocity_estimated", "time_measured"):
            builder.Connect(receiver.GetOutputPort(name), reader.GetInputPort(name))
        ports = add_twist_to_arm(
            builder, control_plant=control_plant, frame_E=kinematics.flange, q0=link.start,
            control_rate_hz=self.control_rate_hz,
            time_step=1.0 / self.command_rate_hz, mapper=self.mapper,
            image=mapper_image_bounds(self.mapper, link.scenario), torques=False)
        writer = add_command_writer(
            builder, lcm=link.lcm, channel=self.command_channel,
            status_channel=self.status_channel, q_start=link.start,
            v_max=control_plant.GetVelocityUpperLimits(), period=1.0 / self.command_rate_hz,
            watchdog_s=self.watchdog_s)
        builder.Connect(ports.desired_state, writer.GetInputPort("desired_state"))
        builder.Connect(reader.GetOutputPort("state"), writer.GetInputPort("state"))
        builder.Connect(reader.GetOutputPort("utime"), writer.GetInputPort("status_utime"))
        for port in ports.arm_state:
            builder.Connect(reader.GetOutputPort("state"), port)
        return ArmSocket(w_E=ports.w_E, v_E=ports.v_E, X_WE=ports.X_WE,
                         state=reader.GetOutputPort("state"), bound=ports.bound,
                         inputs=ports.inputs, link=writer.GetOutputPort("link"),
                         systems={"status": reader, "command": writer, "mapper": ports.mapper,
                                  "integrator": ports.integrator})


def wait_for_start(lcm, arm):
    """The measured joints of the first ``lcmt_iiwa_status`` on ``arm.status_channel``, within
    ``arm.start_timeout_s``: raises :class:`LinkError` when none comes, and ``ValueError``
    when they are more than ``arm.start_tolerance`` from ``arm.q0`` (the start check)."""
    received = []

    def handler(data):
        if not received:
            received.append(lcmt_iiwa_status.decode(data))

    lcm.Subscribe(arm.status_channel, handler)
    deadline = time.monotonic() + arm.start_timeout_s
    while not received and time.monotonic() < deadline:
        lcm.HandleSubscriptions(50)
    if not received:
        raise LinkError(f"arm: no {arm.status_channel} on {arm.lcm_url} within "
                        f"{arm.start_timeout_s:g} s; start the station (tbz-drake station) or "
                        "the driver first")
    measured = status_positions(received[0], len(arm.q0))
    if measured is None:
        raise LinkError(f"arm: {arm.status_channel} reports {received[0].num_joints} joints, "
                        f"not {len(arm.q0)}")
    check_start(measured[0], arm.q0, arm.start_tolerance)
    return measured[0]


def check_start(q, q0, tolerance):
    """Raise ``ValueError`` with one line when a measured joint of ``q`` is more than
    ``tolerance`` [rad] from the expected ``q0``."""
    gap = np.abs(np.asarray(q, dtype=float) - np.asarray(q0, dtype=float))
    k = int(np.argmax(gap))
    if gap[k] > tolerance:
        raise ValueError(f"arm: the measured joints are not where the scenario starts: joint "
                         f"{k + 1} is {gap[k]:.3f} rad from arm.q0 (start_tolerance "
                         f"{tolerance:g}); move the arm to arm.q0, or set arm.q0 to where it is")
