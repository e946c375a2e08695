"""A station's cameras as a device of their own: a process renders them, so the station's arm
keeps real time whatever the renders cost (docs/hardware.md).

A real camera's driver drops a frame it cannot deliver in time; a real arm does not slow down
for it. The station works the same way. Once a frame its
:class:`~tbz_drake.systems.lcm_station.CameraTrigger` hands :meth:`StationCameras.frame` the
arm's joints and the time. When the process is free, it takes the frame: it poses its own copy of
the scene (the arm's ``make_scene`` of the station's scenario), renders the on-board camera and
the teacher's (the fixed camera through its zoom, then held; or the on-board camera's image at
the teach pose, rendered once), compresses them, and sends them back to be published, stamped
with the frame's time. When the process is still busy with an earlier frame, the frame is
dropped and counted as late. ``drop_fraction`` drops a further share of the frames on purpose
(:func:`~tbz_drake.messages.dropped`: the same frames in every run).
"""

import os
import sys
import weakref
from multiprocessing.connection import Connection
from typing import NamedTuple

import numpy as np

from tbz_drake.cameras.render_worker import shut, spawn
from tbz_drake.messages import compress_image, dropped, image_message
from tbz_drake.systems.rendered_camera import RendererUnavailable

#: How long the station waits for the camera process to start [s].
TIMEOUT_S = 120.0
#: The camera process renders on one thread (VTK's software renderer, llvmpipe): on a busy
#: machine two render threads spend their share waiting on each other.
RENDER_THREADS = {}


class Ready(NamedTuple):
    """The camera process's first reply: it has built its scene."""


class StartFailed(NamedTuple):
    """The camera process's first reply when it could not build its scene."""

    reason: str


class Frames(NamedTuple):
    """The camera process's reply to a frame: ``(camera name, compressed image)`` of each
    camera whose image is sent."""

    index: int
    t: float
    images: list


class CameraProcessError(RendererUnavailable):
    """The camera process could not start, or stopped."""


def _serve(conn, scenario, names, drop_fraction, seed):
    """The camera process: build the scene, then render each frame it is sent until told to
    stop. ``names`` are the two cameras' names: the on-board one's and the teacher's."""
    try:
        from pydrake.systems.framework import DiagramBuilder

        from tbz_drake.systems.rendered_camera import OnboardView, add_renderer, render_image

        s = scenario
        builder = DiagramBuilder()
        scene = s.arm.make_scene(builder, s)
        add_renderer(scene.scene_graph, s.camera.backend)
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        query_port = scene.scene_graph.get_query_output_port()
        scene_context = scene.scene_graph.GetMyContextFromRoot(context)
        size = dict(width=s.image_width, height=s.image_height)
        onboard = OnboardView(parent_frame_id=scene.plant.GetBodyFrameIdOrThrow(scene.flange),
                              X_PC=scene.mount(s.X_EC.transform()), A=s.A.matrix(),
                              supersample=s.camera.supersample, **size)
        schedule, X_WF = s.teacher.overlay_camera()
        held, until = None, s.teacher.still_after()
        if schedule is None:  # the on-board camera's own image at the teach pose, once
            scene.set_positions(context, s.teacher.teach_positions(s))
            held = compress_image(onboard.finish(onboard.render(query_port.Eval(scene_context))))
            until = -np.inf
        # else the fixed camera renders through its zoom and a while after it, then holds
    except Exception as error:
        conn.send(StartFailed(" ".join(f"{type(error).__name__}: {error}".split())))
        return
    conn.send(Ready())
    onboard_name, teacher_name = names
    while True:
        try:
            request = conn.recv()
        except EOFError:
            break
        if request is None:
            break
        index, t, q = request
        scene.set_positions(context, q)
        query = query_port.Eval(scene_context)
        images = []
        if not dropped(index, drop_fraction, seed):
            images.append((onboard_name, compress_image(onboard.finish(onboard.render(query)))))
        if t <= until:
            held = compress_image(render_image(query, schedule(t), X_WF, s.image_width,
                                               s.image_height, s.camera.supersample))
        if held is not None and not dropped(index, drop_fraction, seed + 1):
            images.append((teacher_name, held))
        conn.send(Frames(index, t, images))


class StationCameras:
    """The station's end of its camera process (the module's docstring).

    :meth:`frame` takes a frame's index, time and joints, returns the LCM messages of the
    frames the process has finished (``(channel, bytes)``, to publish now) and starts this
    frame if the process is free. :attr:`counts` says, for each camera, ``[sent, dropped,
    late]``: dropped on purpose (``drop_fraction``), or late because the process was still
    rendering an earlier frame (late frames are dropped too).
    """

    def __init__(self, scenario, *, channels, drop_fraction=0.0, seed=0):
        self._channels = dict(channels)  # camera name -> channel
        self._names = list(self._channels)
        self._drop, self._seed = float(drop_fraction), int(seed)
        self._sent = {name: 0 for name in self._names}
        self._dropped = {name: 0 for name in self._names}
        self._late = 0
        self._busy = False
        self._ready = False
        self._process, self._conn = spawn("tbz_drake.cameras.station_cameras",
                                          env={**os.environ, **RENDER_THREADS})
        self._conn.send((scenario, self._names, self._drop, self._seed))
        self._finalizer = weakref.finalize(self, shut, self._conn, self._process)

    def _reply(self, timeout):
        if not self._conn.poll(timeout):
            return None
        try:
            reply = self._conn.recv()
        except (EOFError, OSError):
            raise CameraProcessError(
                f"the camera process stopped (exit code {self._process.poll()})") from None
        if isinstance(reply, StartFailed):
            raise CameraProcessError(f"the camera process could not start: {reply.reason}")
        return reply

    def wait_ready(self):
        """Wait until the process has built its scene (at most :data:`TIMEOUT_S`)."""
        while not self._ready:
            reply = self._reply(TIMEOUT_S)
            if reply is None:
                raise CameraProcessError(f"the camera process did not start in {TIMEOUT_S:g} s")
            self._ready = isinstance(reply, Ready)

    def _collect(self, timeout):
        """The messages of the frame in flight once it is done (waiting up to ``timeout``)."""
        messages = []
        reply = self._reply(timeout) if self._busy else None
        if reply is None:
            return messages
        self._busy = False
        sent = {name for name, _ in reply.images}
        for name, compressed in reply.images:
            messages.append((self._channels[name],
                             image_message(reply.t, compressed, name).encode()))
        for name in self._names:
            if name in sent:
                self._sent[name] += 1
            else:
                self._dropped[name] += 1
        return messages

    def flush(self, timeout=TIMEOUT_S):
        """The messages of the frame in flight, waiting for it (at most ``timeout``)."""
        self.wait_ready()
        return self._collect(timeout)

    def frame(self, index, t, q):
        """The messages to publish now, and this frame started if the process is free (see
        the class's docstring)."""
        self.wait_ready()
        messages = self._collect(0.0)
        if self._busy:
            self._late += 1
            for name in self._names:
                self._dropped[name] += 1
        else:
            self._conn.send((int(index), float(t), np.asarray(q, dtype=float).tolist()))
            self._busy = True
        return messages

    @property
    def counts(self):
        """``{camera name: [sent, dropped, late]}`` so far (late frames are among the
        dropped)."""
        return {name: [self._sent[name], self._dropped[name], self._late]
                for name in self._names}

    def close(self):
        """Stop the process."""
        self._finalizer()


def main(argv=None):
    """The camera process's entry: ``python -m tbz_drake.cameras.station_cameras FD``, with the
    connection's file descriptor; its first message is :func:`_serve`'s arguments."""
    conn = Connection(int((argv or sys.argv)[1]))
    try:
        scenario, names, drop_fraction, seed = conn.recv()
    except EOFError:
        return
    _serve(conn, scenario, names, drop_fraction, seed)


if __name__ == "__main__":
    # Run the imported module's main, not this __main__ copy's, so that the replies pickle as
    # tbz_drake.cameras.station_cameras's classes, which the station's process can read.
    from tbz_drake.cameras.station_cameras import main as module_main

    module_main()
