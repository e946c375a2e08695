"""The camera-in-hand rendered in a process of its own, one frame behind the loop, against the
same camera rendered in the loop with one frame of latency: the same images, so the same run."""

import os
import signal

import numpy as np
import pytest
from conftest import run_quietly, scenario_of
from pydrake.systems.analysis import Simulator

from tbz_drake.builder import build_diagram
from tbz_drake.cameras.render_worker import MAX_RUNNING, RenderProcessError, RenderWorker
from tbz_drake.cameras.rendered import InLoop, RenderProcess
from tbz_drake.systems import ProcessRenderedCamera, RendererUnavailable

SHORT_TBS = "{teacher: !Showing {}, duration: 2.0, camera: !Rendered {%s}}"


def built_or_skip(text):
    try:
        return build_diagram(scenario_of(text))
    except RendererUnavailable as error:
        pytest.skip(str(error))


def onboard_worker(built):
    camera = next(s for s in built.diagram.GetSubsystemByName("onboard_camera").GetSystems()
                  if isinstance(s, ProcessRenderedCamera))
    return camera, camera.process


def test_the_default_renders_in_a_process_one_frame_behind():
    s = scenario_of("{camera: !Rendered {}}")
    assert isinstance(s.camera.render, RenderProcess) and s.camera.latency_frames == 1


@pytest.mark.slow  # a render process and two rendered runs, about 15 s
def test_the_process_gives_the_in_loop_cameras_images_with_one_frame_of_latency():
    built_or_skip(SHORT_TBS % "")  # skips where the renderer cannot start
    process = run_quietly(scenario_of(SHORT_TBS % ""))
    in_loop = run_quietly(scenario_of(SHORT_TBS % "render: !InLoop {}"))
    no_latency = run_quietly(scenario_of(SHORT_TBS % "render: !InLoop {}, latency_frames: 0"))
    for key in ("w_E", "v_E", "q"):
        assert np.array_equal(np.asarray(process[key]), np.asarray(in_loop[key])), key
    # One frame of latency: the same start, then the arm a little behind (at most what it
    # moves in a few frames of its fastest motion).
    q, q0 = np.asarray(in_loop["q"]), np.asarray(no_latency["q"])
    assert np.array_equal(q[0], q0[0]) and not np.array_equal(q, q0)
    assert np.abs(q - q0).max() < 0.05


def test_a_second_simulation_of_one_diagram_repeats_the_first_through_the_process():
    built = built_or_skip(SHORT_TBS % "")
    camera, worker = onboard_worker(built)
    images = []
    for _ in range(2):
        simulator = Simulator(built.diagram)
        simulator.Initialize()
        simulator.AdvanceTo(0.5 + 1e-6)  # frames at 0, 1/30, ..., 0.5
        context = camera.GetMyContextFromRoot(simulator.get_context())
        images.append(np.array(camera.GetOutputPort("color_image").Eval(context).data))
        assert camera.GetOutputPort("frames_rendered").Eval(context)[0] == 16
    assert np.array_equal(images[0], images[1]) and images[0].any()
    # One image collected a frame in each simulation; the first simulation's last request,
    # never collected, is passed over by the second.
    assert worker.renders == 2 * 16


def test_a_render_process_that_dies_stops_the_run_with_one_line():
    built = built_or_skip(SHORT_TBS % "")
    _, worker = onboard_worker(built)
    simulator = Simulator(built.diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.1)
    os.kill(worker.pid, signal.SIGKILL)
    with pytest.raises(RenderProcessError, match=r"the render process stopped \(exit code") as err:
        simulator.AdvanceTo(0.5)
    assert "\n" not in str(err.value)
    assert isinstance(err.value, RendererUnavailable)  # the command line prints it in one line


def test_a_run_whose_render_process_dies_keeps_what_ran(tmp_path):
    from pydrake.systems.framework import EventStatus

    built = built_or_skip(SHORT_TBS % "")
    _, worker = onboard_worker(built)
    killed = []

    def kill_once(context):
        if context.get_time() > 0.3 and not killed:
            killed.append(context.get_time())
            os.kill(worker.pid, signal.SIGKILL)
        return EventStatus.Succeeded()

    results = run_quietly(scenario_of(SHORT_TBS % ""), built=built, monitor=kill_once)
    final = results["final"]
    assert killed and not final["converged"]
    assert final["stopped"].startswith("the render process stopped (exit code")
    assert 0.3 < results["t"][-1] < 0.5 and final["verdict"].startswith("stopped at")


def test_at_most_two_processes_run_and_a_stopped_one_starts_again():
    s = scenario_of("{camera: !Rendered {}}")
    built_or_skip("{camera: !Rendered {render: !InLoop {}}}")  # skips without a renderer
    first, second = RenderWorker(s), RenderWorker(s)
    image = first.collect(first.request(s.arm.q0)).copy()  # first is now the last used
    third = RenderWorker(s)
    assert MAX_RUNNING == 2
    assert first.running and not second.running and third.running
    with pytest.raises(ProcessLookupError):
        os.kill(second.pid, 0)
    # Asked again, the stopped one starts again, renders the same frame, and stops the one
    # used least recently.
    assert np.array_equal(second.collect(second.request(s.arm.q0)), image) and image.any()
    assert second.starts == 2 and second.running and not first.running and third.running
    for worker in (first, second, third):
        worker.close()
    assert not any(w.running for w in (first, second, third))


def test_a_process_that_cannot_build_its_scene_says_why():
    s = scenario_of("{camera: !Rendered {}}")
    worker = RenderWorker(s, backend="no-such-backend")
    with pytest.raises(RenderProcessError, match="the render process could not start: "):
        worker.wait_ready()
    worker.close()


@pytest.mark.parametrize("text, match", [
    ("{camera: !Rendered {latency_frames: 0}}",
     r"camera.latency_frames: 0 needs render: !InLoop \{\}"),
    ("{camera: !Rendered {latency_frames: 2}}", r"camera.latency_frames: must be 0 or 1"),
    ("{camera: !Rendered {render: !Thread {}}}", r"camera.render: "),
])
def test_bad_render_settings_are_named(text, match):
    with pytest.raises(ValueError, match=match):
        scenario_of(text)


def test_in_the_loop_with_no_latency_is_still_a_choice():
    s = scenario_of("{camera: !Rendered {render: !InLoop {}, latency_frames: 0}}")
    assert isinstance(s.camera.render, InLoop) and s.camera.latency_frames == 0
