"""The controller socket: the ports every controller exports, and what each one declares.

A controller is one named Diagram (``controller``) whose exported ports are the socket's
required ones plus any of its optional ones (:data:`SOCKET`). The factory declares which
optional ports its diagram has by exporting them (:func:`export_socket`), so the builder wires
exactly those and never probes for names.
"""

from dataclasses import dataclass

from pydrake.systems.framework import DiagramBuilder

from tbz_drake.control.baselines import LawController
from tbz_drake.phases import Phase, phase_offset
from tbz_drake.systems import BaselineServoController


@dataclass(frozen=True)
class SocketSpec:
    """Port names of the socket, with what each carries."""

    inputs: dict
    optional_inputs: dict
    outputs: dict
    optional_outputs: dict


SOCKET = SocketSpec(
    inputs={"pixels": "the on-board camera's pixels (2N, row-major u, v)",
            "valid": "their yes/no flags (N)",
            "p_star": "the desired pixels (2N)",
            "recorded": "yes once p_star holds the desired image (1)"},
    optional_inputs={"X_WE": "E's measured pose in W (16, row-major), from the arm",
                     "vanishing_points": "the rig's vanishing points in the on-board image (3M)",
                     "q_star": "the rig's vanishing points in the desired image (3M)",
                     "frame_time": "when the on-board camera's current frame was taken [s] "
                                   "(1), where its images come over a link: a controller "
                                   "that has it acts only on a new frame"},
    outputs={"w_E": "the end effector's angular velocity command, in E [rad/s] (3)",
             "v_E": "its linear velocity command, in E [m/s] (3)",
             "e_w": "the paper's rotation error of the same frame, eq. (39) (3)",
             "e_v": "the paper's translation error of the same frame, eq. (53) (3)",
             "status": "a STATUS code (1); the twist is zero unless it is ok",
             "features_in_use": "how many visible features the frame used (1)"},
    optional_outputs={"stage": "the precision stage: 0 the paper's laws, 1 the image law (1)",
                      "z1_star_hat": "the adaptive estimate of Z1* [m] (1)",
                      "caution": "the adaptive depth's scale on the translation command (1)"})


@dataclass
class ControllerSocket:
    """A built controller: its Diagram and the socket ports it exports."""

    diagram: object
    inputs: tuple
    """The input names it exports: every required one, then its optional ones."""
    outputs: tuple
    """The output names it exports: every required one, then its optional ones."""

    def __post_init__(self):
        for kind, names, required, optional in (
                ("input", self.inputs, SOCKET.inputs, SOCKET.optional_inputs),
                ("output", self.outputs, SOCKET.outputs, SOCKET.optional_outputs)):
            missing = [n for n in required if n not in names]
            unknown = [n for n in names if n not in required and n not in optional]
            if missing or unknown:
                raise ValueError(f"controller {self.diagram.get_name()}: the socket's {kind} "
                                 f"ports do not fit (missing {missing}, unknown {unknown})")
        d = self.diagram
        exported = ({d.get_input_port(k).get_name() for k in range(d.num_input_ports())},
                    {d.get_output_port(k).get_name() for k in range(d.num_output_ports())})
        if exported != (set(self.inputs), set(self.outputs)):
            raise ValueError(f"controller {d.get_name()}: its Diagram exports {exported}, not "
                             f"the declared {self.inputs} and {self.outputs}")

    def input(self, name):
        """The diagram's exported input port ``name``."""
        return self.diagram.GetInputPort(name)

    def output(self, name):
        """The diagram's exported output port ``name``."""
        return self.diagram.GetOutputPort(name)


def law_socket(law, calibration):
    """The socket of a baseline-style controller: one
    :class:`~tbz_drake.systems.BaselineServoController` running ``law`` (an object with
    ``camera_twist``, such as :class:`~tbz_drake.control.baselines.IbvsLaw`) on the TBZ
    estimate (:class:`~tbz_drake.control.baselines.LawController`) once a frame."""
    cal = calibration
    builder = DiagramBuilder()
    controller = LawController(law, A_hat=cal.A_hat, R_EC_hat=cal.R_EC_hat,
                               Z1_star_hat=cal.Z1_star_hat)
    system = builder.AddNamedSystem("law", BaselineServoController(
        controller=controller, num_markers=cal.num_markers, rate_hz=cal.rate_hz,
        offset=phase_offset(Phase.ESTIMATE, cal.rate_hz)))
    return export_socket(
        builder, inputs={name: [system.GetInputPort(name)] for name in SOCKET.inputs},
        outputs={name: system.GetOutputPort(name) for name in SOCKET.outputs})


def export_socket(builder, *, inputs, outputs, name="controller"):
    """Export ``inputs`` (socket name -> list of inner input ports, all fed by that input) and
    ``outputs`` (socket name -> inner output port) of the systems in ``builder``, build the
    Diagram ``name`` and return its :class:`ControllerSocket`."""
    for port_name, ports in inputs.items():
        builder.ExportInput(ports[0], port_name)
        for port in ports[1:]:
            builder.ConnectInput(port_name, port)
    for port_name, port in outputs.items():
        builder.ExportOutput(port, port_name)
    diagram = builder.Build()
    diagram.set_name(name)
    for names, known in ((inputs, (*SOCKET.inputs, *SOCKET.optional_inputs)),
                         (outputs, (*SOCKET.outputs, *SOCKET.optional_outputs))):
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(f"controller {name}: {unknown} are not ports of the socket")
    return ControllerSocket(
        diagram, tuple(n for n in (*SOCKET.inputs, *SOCKET.optional_inputs) if n in inputs),
        tuple(n for n in (*SOCKET.outputs, *SOCKET.optional_outputs) if n in outputs))

