"""The loop's end and the far end of the render process (``camera: !Rendered {render:
!RenderProcess {}}``, the default; docs/cameras.md).

Drake's VTK render holds the GIL and its EGL context is bound to the thread that made it, so a
thread cannot overlap it with the loop (docs/benchmarks.md). A second process can. It builds
its own copy of the scene (the arm's ``make_scene`` of the same scenario: the plate,
the stand, any occluder are welded, so the arm's joint angles are all that moves), renders the
frame it is sent, warps it (:class:`~tbz_drake.systems.rendered_camera.OnboardView`) and writes
the image into shared memory. :class:`~tbz_drake.systems.render_process.ProcessRenderedCamera`
sends frame k's joint angles and takes the image of frame k - 1.
"""

import collections
import contextlib
import socket
import subprocess
import sys
import weakref
from multiprocessing import resource_tracker, shared_memory
from multiprocessing.connection import Connection
from typing import NamedTuple

import numpy as np

from tbz_drake.systems.rendered_camera import RendererUnavailable

#: How long the loop waits for the render process to start or to answer [s].
TIMEOUT_S = 120.0


class Ready(NamedTuple):
    """The render process's first reply: it has built its scene."""


class StartFailed(NamedTuple):
    """The render process's first reply when it could not build its scene."""

    reason: str


class Rendered(NamedTuple):
    """The reply to a request: its image is in the shared block."""

    request_id: int


class RenderProcessError(RendererUnavailable):
    """The render process could not start, or stopped answering (the command line prints it
    in one line, as it does when the renderer cannot start)."""


def _serve(conn, scenario, supersample, backend, memory_name, shape):
    """The render process: build the scene, then render each request until told to stop."""
    try:
        from pydrake.systems.framework import DiagramBuilder

        from tbz_drake.systems.rendered_camera import OnboardView, add_renderer

        memory = shared_memory.SharedMemory(name=memory_name)
        # The loop's process owns the block and unlinks it; this one only attaches.
        resource_tracker.unregister(memory._name, "shared_memory")
        image = np.ndarray(shape, dtype=np.uint8, buffer=memory.buf)
        builder = DiagramBuilder()
        scene = scenario.arm.make_scene(builder, scenario)
        add_renderer(scene.scene_graph, backend)
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        plant = scene.plant
        scene_context = scene.scene_graph.GetMyContextFromRoot(context)
        query_port = scene.scene_graph.get_query_output_port()
        view = OnboardView(parent_frame_id=plant.GetBodyFrameIdOrThrow(scene.flange),
                           X_PC=scene.mount(scenario.X_EC.transform()), A=scenario.A.matrix(),
                           width=scenario.image_width, height=scenario.image_height,
                           supersample=supersample)
    except Exception as error:
        conn.send(StartFailed(" ".join(f"{type(error).__name__}: {error}".split())))
        return
    conn.send(Ready())
    while True:
        try:
            request = conn.recv()
        except EOFError:
            break
        if request is None:
            break
        request_id, q = request
        scene.set_positions(context, q)
        image[:] = view.finish(view.render(query_port.Eval(scene_context)))
        conn.send(Rendered(request_id))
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
        process, self._conn = spawn("tbz_drake.cameras.render_worker")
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
            reply = self._conn.recv()
        except (EOFError, OSError):
            raise RenderProcessError(
                f"the render process stopped (exit code {self._process.poll()})") from None
        if isinstance(reply, StartFailed):
            raise RenderProcessError(f"the render process could not start: {reply.reason}")
        return reply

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
            done = self._receive().request_id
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


def spawn(module, env=None):
    """``(process, connection)``: ``python -m module FD`` started with one end of a socket pair
    (its file descriptor FD), and the other end here. A plain subprocess, not multiprocessing's
    spawn: that would run the user's main script again in the child when it has no __main__
    guard."""
    ours, theirs = socket.socketpair()
    process = subprocess.Popen(
        [sys.executable, "-m", module, str(theirs.fileno())], pass_fds=(theirs.fileno(),),
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    theirs.close()
    return process, Connection(ours.detach())


def shut(conn, process):
    """Ask a :func:`spawn`-ed process to stop (``None``), kill it if it has not within 5 s, and
    close the connection."""
    with contextlib.suppress(OSError, ValueError):  # the worker is gone already
        conn.send(None)
    try:
        process.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    conn.close()


def _shut(conn, process, memory):
    shut(conn, process)
    with contextlib.suppress(BufferError):  # a view of it is still alive; it goes with that
        memory.close()
    memory.unlink()


def main(argv=None):
    """The render process's entry: ``python -m tbz_drake.cameras.render_worker FD``, with the
    connection's file descriptor; its first message is :func:`_serve`'s arguments."""
    conn = Connection(int((argv or sys.argv)[1]))
    try:
        scenario, supersample, backend, memory_name, shape = conn.recv()
    except EOFError:
        return
    _serve(conn, scenario, supersample, backend, memory_name, shape)


if __name__ == "__main__":
    # Run the imported module's main, not this __main__ copy's, so that the replies pickle as
    # tbz_drake.cameras.render_worker's classes, which the loop's process can read.
    from tbz_drake.cameras.render_worker import main as module_main

    module_main()
