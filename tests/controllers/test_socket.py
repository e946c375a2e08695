"""The controller socket: a controller's Diagram must export every required port, may export
the optional ones it declares, and nothing else."""

import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, PassThrough

from tbz_drake.controllers.socket import SOCKET, ControllerSocket, export_socket


def build(inputs, outputs):
    builder = DiagramBuilder()
    ins = {name: [builder.AddSystem(PassThrough(1)).get_input_port()] for name in inputs}
    outs = {name: builder.AddSystem(ConstantVectorSource([0.0])).get_output_port()
            for name in outputs}
    return export_socket(builder, inputs=ins, outputs=outs, name="controller")


def test_a_socket_lists_its_ports_in_the_specs_order():
    socket = build(["X_WE", *SOCKET.inputs], [*SOCKET.outputs, "stage"])
    assert socket.inputs == (*SOCKET.inputs, "X_WE")
    assert socket.outputs == (*SOCKET.outputs, "stage")
    assert socket.diagram.get_name() == "controller"


def test_a_missing_or_unknown_port_is_refused():
    with pytest.raises(ValueError, match=r"missing \['status'\]"):
        build(SOCKET.inputs, [n for n in SOCKET.outputs if n != "status"])
    with pytest.raises(ValueError, match=r"\['torque'\] are not ports of the socket"):
        build(SOCKET.inputs, [*SOCKET.outputs, "torque"])
    socket = build(SOCKET.inputs, SOCKET.outputs)
    with pytest.raises(ValueError, match="its Diagram exports"):
        ControllerSocket(socket.diagram, socket.inputs, (*socket.outputs, "stage"))
