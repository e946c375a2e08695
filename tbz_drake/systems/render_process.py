"""The camera-in-hand rendered in a process of its own, one frame behind the loop
(``camera: !Rendered {render: !RenderProcess {}}``, the default; docs/cameras.md).

Drake's VTK render holds the GIL and its EGL context is bound to the thread that made it, so a
thread cannot overlap it with the loop (docs/benchmarks.md). A second process can. It builds
its own copy of the scene (:func:`~tbz_drake.scene.add_scene` of the same scenario: the plate,
the stand, any occluder are welded, so the arm's joint angles are all that moves), renders the
frame it is sent, warps it (:class:`~tbz_drake.systems.rendered_camera.OnboardView`) and writes
the image into shared memory. The loop sends frame k's joint angles and takes the image of frame
k - 1, so it waits only when the render is slower than the rest of a frame: a camera with one
frame of latency.
"""

import collections
import socket
import subprocess
import sys
import weakref
from multiprocessing import resource_tracker, shared_memory
from multiprocessing.connection import Connection

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from tbz_drake._checks import positive_scalar
from tbz_drake.systems.rendered_camera import RendererUnavailable

#: How long the loop waits for the render process to start or to answer [s].
TIMEOUT_S = 120.0


class RenderProcessError(RendererUnavailable):
    """The render process could not start, or stopped answering (the command line prints it
    in one line, as it does when the renderer cannot start)."""


def _serve(conn, scenario, supersample, backend, memory_name, shape):
    """The render process: build the scene, then render each request until told to stop."""
    try:
        from pydrake.systems.framework import DiagramBuilder

        from tbz_drake.scene import add_scene
        from tbz_drake.systems.rendered_camera import OnboardView, add_renderer

        memory = shared_memory.SharedMemory(name=memory_name)
        # The loop's process owns the block and unlinks it; this one only attaches.
        resource_tracker.unregister(memory._name, "shared_memory")
        image = np.ndarray(shape, dtype=np.uint8, buffer=memory.buf)
        builder = DiagramBuilder()
        scene = add_scene(builder, scenario)
        add_renderer(scene.scene_graph, backend)
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        plant, arm = scene.plant, scene.arm
        plant_context = plant.GetMyContextFromRoot(context)
        scene_context = scene.scene_graph.GetMyContextFromRoot(context)
        query_port = scene.scene_graph.get_query_output_port()
        view = OnboardView(parent_frame_id=plant.GetBodyFrameIdOrThrow(scene.flange),
                           X_PC=scenario.X_EC.transform(), A=scenario.A.matrix(),
                           width=scenario.image_width, height=scenario.image_height,
                           supersample=supersample)
    except Exception as error:  # noqa: BLE001 -- reported to the loop in one line
        conn.send(("error", " ".join(f"{type(error).__name__}: {error}".split())))
        return
    conn.send(("ready", None))
    while True:
        try:
            request = conn.recv()
        except EOFError:
            break
        if request is None:
            break
        request_id, q = request
        plant.SetPositions(plant_context, arm, q)
        image[:] = view.finish(view.render(query_port.Eval(scene_context)))
        conn.send(("done", request_id))
    memory.close()


#: At most this many render processes run at once: starting another stops the one used least
#: recently, which starts again (its scene built anew) when its camera next asks for a frame.
#: A diagram's Python systems can outlive it in reference cycles, so their processes could
#: otherwise pile up.
MAX_RUNNING = 2
_running = collections.OrderedDict()  # id(worker) -> weakref to a RenderWorker that runs


class RenderWorker:
    """The loop's end of a render process for the camera-in-hand of ``scenario``.

    :meth:`request` sends a frame's joint angles; :meth:`collect` waits for that frame's image
    (a view of the shared block, valid until the next request). Requests are answered in order,
    one at a time. The process starts at construction, so it builds its scene while the loop
    builds the diagram. It stops at :meth:`close`, when this object is collected, at exit, or
    when :data:`MAX_RUNNING` others have started since it was last used; a request after that
    starts it again.
    """

    def __init__(self, scenario, *, supersample=1, backend=""):
        self._args = (scenario, int(supersample), backend)
        self._shape = (scenario.image_height, scenario.image_width, 4)
        self._next_id = 0
        self.renders = 0
        self.starts = 0
        self._finalizer = None
        self._start()

    def _start(self):
        memory = shared_memory.SharedMemory(create=True, size=int(np.prod(self._shape)))
        self.image = np.ndarray(self._shape, dtype=np.uint8, buffer=memory.buf)
        # A plain subprocess, not multiprocessing's spawn: that would run the user's main
        # script again in the child when it has no __main__ guard.
        ours, theirs = socket.socketpair()
        process = subprocess.Popen(
            [sys.executable, "-m", "tbz_drake.systems.render_process", str(theirs.fileno())],
            pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        theirs.close()
        self._conn = Connection(ours.detach())
        self._conn.send((*self._args, memory.name, self._shape))
        self._process = process
        self._ready = False
        self._in_flight = []
        self.starts += 1
        self._finalizer = weakref.finalize(self, _shut, self._conn, process, memory)
        _running[id(self)] = weakref.ref(self)
        _running.move_to_end(id(self))
        while len(_running) > MAX_RUNNING:
            _, oldest = _running.popitem(last=False)
            worker = oldest()
            if worker is not None:
                worker.close()

    @property
    def running(self):
        """Whether its process runs (it starts again on the next request if not)."""
        return self._finalizer is not None and self._finalizer.alive

    def _receive(self):
        if not self._conn.poll(TIMEOUT_S):
            raise RenderProcessError(f"the render process did not answer in {TIMEOUT_S:g} s")
        try:
            kind, value = self._conn.recv()
        except (EOFError, OSError):
            raise RenderProcessError(
                f"the render process stopped (exit code {self._process.poll()})") from None
        if kind == "error":
            raise RenderProcessError(f"the render process could not start: {value}")
        return kind, value

    @property
    def pid(self):
        """The render process's id."""
        return self._process.pid

    def wait_ready(self):
        """Wait until the process has built its scene (at most :data:`TIMEOUT_S`), starting it
        again if it was stopped."""
        if not self.running:
            self._start()
        if id(self) in _running:
            _running.move_to_end(id(self))
        if not self._ready:
            self._receive()
            self._ready = True

    def request(self, q):
        """Send joint angles ``q`` to render; returns the request's id."""
        self.wait_ready()
        request_id = self._next_id
        self._next_id += 1
        self._conn.send((request_id, np.asarray(q, dtype=float).tolist()))
        self._in_flight.append(request_id)
        return request_id

    def collect(self, request_id):
        """The image (H, W, 4) of request ``request_id``, waiting for it; None if it is not in
        flight (already collected, from another simulation, or lost when the process was
        stopped). Answers to earlier requests that nobody collected are passed over."""
        if not self.running or request_id not in self._in_flight:
            return None
        while True:
            _, done = self._receive()
            self._in_flight.remove(done)
            if done == request_id:
                self.renders += 1
                return self.image

    def close(self):
        """Stop the process and free the shared block."""
        _running.pop(id(self), None)
        self.image = None  # the block's last view here
        if self._finalizer is not None:
            self._finalizer()


def _shut(conn, process, memory):
    try:
        conn.send(None)
    except (OSError, ValueError):
        pass
    try:
        process.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    conn.close()
    try:
        memory.close()
    except BufferError:  # a view of it is still alive; the block goes when that does
        pass
    memory.unlink()


class ProcessRenderedCamera(LeafSystem):
    """The camera-in-hand's image from a :class:`RenderWorker`, one frame behind.

    .. pydrake_system::

        name: ProcessRenderedCamera
        input_ports:
        - arm_state
        output_ports:
        - color_image
        - frames_rendered

    ``arm_state`` is the arm's ``[q, v]`` (the plant's state output of its model instance).
    Each frame (a periodic update at ``rate_hz``) it takes the image of the joint angles it sent
    a frame before, and sends this frame's: the image of frame k shows the scene of frame
    k - 1 (at the first frame, of frame 0, rendered while the loop waits), as
    ``OnboardRenderedCamera(latency_frames=1)`` does in the loop's own process. The joint angles
    in flight and their request are this system's state, so a second simulation starts afresh;
    a request that another simulation already collected is rendered again from those angles.
    """

    def __init__(self, *, process, num_positions, width=640, height=480, rate_hz=30.0):
        super().__init__()
        self._process = process
        self._nq = int(num_positions)
        period = 1.0 / positive_scalar(rate_hz, "rate_hz")
        self._state_in = self.DeclareVectorInputPort("arm_state", 2 * self._nq)
        self._image = self.DeclareAbstractState(AbstractValue.Make(ImageRgba8U(width, height)))
        # [frames rendered, the request in flight (-1: none), its joint angles (nq)]
        self._flight = self.DeclareDiscreteState(np.r_[0.0, -1.0, np.zeros(self._nq)])
        self.DeclareVectorOutputPort("frames_rendered", 1, self._calc_count,
                                     {self.discrete_state_ticket(self._flight)})
        self.DeclareStateOutputPort("color_image", self._image)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        # The simulation starts once the process has built its scene.
        self.DeclareInitializationUnrestrictedUpdateEvent(self._start)

    @property
    def process(self):
        """The :class:`RenderWorker` it renders with."""
        return self._process

    def _calc_count(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._flight).get_value()[:1])

    def _start(self, context, state):
        self._process.wait_ready()

    def _update(self, context, state):
        flight = state.get_mutable_discrete_state(int(self._flight))
        count, pending, *q_pending = flight.get_value()
        q = self._state_in.Eval(context)[:self._nq]
        image = None
        if pending >= 0:
            image = self._process.collect(int(pending))
            if image is None:  # collected by another simulation: render those angles again
                image = self._process.collect(self._process.request(q_pending))
        else:  # the first frame: nothing in flight yet
            image = self._process.collect(self._process.request(q))
        held = state.get_mutable_abstract_state(int(self._image)).get_mutable_value()
        held.mutable_data[:] = image
        flight.SetFromVector(np.r_[count + 1.0, self._process.request(q), q])


def main(argv=None):
    """The render process's entry: ``python -m tbz_drake.systems.render_process FD``, with the
    connection's file descriptor; its first message is :func:`_serve`'s arguments."""
    conn = Connection(int((argv or sys.argv)[1]))
    try:
        scenario, supersample, backend, memory_name, shape = conn.recv()
    except EOFError:
        return
    _serve(conn, scenario, supersample, backend, memory_name, shape)


if __name__ == "__main__":
    main()
