"""The LCM link's messages and systems, on an in-process bus (``memq://``): the arm's status
and commands, the watchdog, the velocity bound, the images and their counts, the start check
and the scenario's checks. The two-process runs are in test_two_processes.py."""

import numpy as np
import pytest
from drake import lcmt_iiwa_command, lcmt_iiwa_status, lcmt_image, lcmt_image_array
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import IiwaStatusReceiver
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource

from tbz_drake.arms.lcm_iiwa import LcmIiwa, LinkError, check_start, check_url, wait_for_start
from tbz_drake.messages import (
    BadMessage,
    command_message,
    command_positions,
    compress_image,
    dropped,
    image_from_message,
    image_message,
    status_message,
    status_positions,
)
from tbz_drake.systems.lcm_link import (
    IiwaStatusReader,
    LcmDrain,
    LcmImageReader,
    add_command_writer,
)
from tbz_drake.systems.lcm_station import IiwaCommandReader

Q0 = np.array([0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 1.654])


def test_messages_round_trip_through_their_bytes():
    q, v = Q0, np.linspace(-0.1, 0.1, 7)
    status = lcmt_iiwa_status.decode(status_message(1.25, q, v, q + 0.01).encode())
    assert status.utime == 1_250_000
    got = status_positions(status, 7)
    assert np.allclose(got[0], q) and np.allclose(got[1], v)
    assert status_positions(status, 6) is None  # not the arm's joints
    assert status_positions(lcmt_iiwa_status(), 7) is None  # the empty message
    command = lcmt_iiwa_command.decode(command_message(0.5, q).encode())
    assert np.allclose(command_positions(command, 7), q) and command.num_torques == 0
    command.joint_position = [*q[:2], float("nan"), *q[3:]]
    assert command_positions(command, 7) is None
    rgba = np.random.default_rng(0).integers(0, 256, (6, 8, 4), dtype=np.uint8)
    message = lcmt_image_array.decode(image_message(2.0, compress_image(rgba), "cam").encode())
    assert message.header.utime == 2_000_000 and message.images[0].header.frame_name == "cam"
    assert np.array_equal(image_from_message(message), rgba)


def test_a_message_that_is_not_an_rgba_image_is_named():
    rgba = np.zeros((4, 4, 4), np.uint8)
    message = image_message(0.0, compress_image(rgba), "cam")
    message.images[0].data = b"not zlib"
    with pytest.raises(BadMessage, match="does not decompress"):
        image_from_message(message)
    message = image_message(0.0, compress_image(rgba), "cam")
    message.images[0].width = 5
    with pytest.raises(BadMessage, match="do not make a 5x4 RGBA image"):
        image_from_message(message)
    message.images[0].pixel_format = lcmt_image.PIXEL_FORMAT_GRAY
    with pytest.raises(BadMessage, match="no RGBA image"):
        image_from_message(message)
    with pytest.raises(ValueError, match=r"rgba: must be an \(H, W, 4\) image"):
        compress_image(np.zeros((4, 4, 3), np.uint8))


def test_the_dropped_frames_are_the_fraction_asked_and_the_same_every_time():
    frames = range(20000)
    drops = [dropped(k, 0.2, seed=3) for k in frames]
    assert abs(np.mean(drops) - 0.2) < 0.01
    assert drops == [dropped(k, 0.2, seed=3) for k in frames]
    assert drops != [dropped(k, 0.2, seed=4) for k in frames]
    assert not any(dropped(k, 0.0, seed=3) for k in frames)


@pytest.mark.parametrize("url, ok", [
    ("memq://", True), ("udpm://239.241.129.92:20185?ttl=0", True),
    ("udpm://239.255.76.67:7667?recv_buf_size=2097152&ttl=0", True),
    ("udpm://239.255.76.67:7667?ttl=1", False), ("udpm://239.255.76.67:7667", False),
    ("udpm://10.0.0.5:7667?ttl=0", False), ("tcpq://localhost:7700", False)])
def test_only_a_bus_that_stays_on_this_machine_is_accepted(url, ok):
    if ok:
        check_url(url, "arm.lcm_url")
    else:
        with pytest.raises(ValueError, match=r"arm\.lcm_url: must be memq://, or udpm:// to a "
                                             r"multicast address with \?ttl=0"):
            check_url(url, "arm.lcm_url")


def _simulate(builder, t):
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    status = simulator.AdvanceTo(t)
    return diagram, simulator, status


def test_the_status_reader_holds_the_start_until_a_status_arrives():
    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddSystem(LcmDrain(lcm, 1e-3))
    subscriber = builder.AddSystem(LcmSubscriberSystem.Make("STATUS", lcmt_iiwa_status, lcm,
                                                            use_cpp_serializer=True))
    receiver = builder.AddSystem(IiwaStatusReceiver(7))
    builder.Connect(subscriber.get_output_port(), receiver.get_input_port())
    reader = builder.AddSystem(IiwaStatusReader(Q0))
    for name in ("position_measured", "velocity_estimated", "time_measured"):
        builder.Connect(receiver.GetOutputPort(name), reader.GetInputPort(name))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    context = reader.GetMyContextFromRoot(simulator.get_context())
    assert np.allclose(reader.GetOutputPort("state").Eval(context), np.r_[Q0, np.zeros(7)])
    assert reader.GetOutputPort("utime").Eval(context)[0] == -1
    lcm.Publish("STATUS", status_message(0.7, Q0 + 0.1, np.ones(7), Q0).encode())
    simulator.AdvanceTo(0.01)
    context = reader.GetMyContextFromRoot(simulator.get_context())
    assert np.allclose(reader.GetOutputPort("state").Eval(context), np.r_[Q0 + 0.1, np.ones(7)])
    assert reader.GetOutputPort("utime").Eval(context)[0] == 700_000


def _writer(lcm, desired, watchdog_s=0.2, status_utime=None):
    """A command writer fed a constant desired state, the start as the measured state, and
    (when given) a source of status times; commands are caught on COMMAND."""
    builder = DiagramBuilder()
    builder.AddSystem(LcmDrain(lcm, 1e-3))
    v_max = np.full(7, 1.5)
    writer = add_command_writer(builder, lcm=lcm, channel="COMMAND", status_channel="STATUS",
                                q_start=Q0, v_max=v_max, period=0.005, watchdog_s=watchdog_s)
    builder.Connect(builder.AddSystem(ConstantVectorSource(np.r_[desired, np.zeros(7)]))
                    .get_output_port(), writer.GetInputPort("desired_state"))
    builder.Connect(builder.AddSystem(ConstantVectorSource(np.r_[Q0, np.zeros(7)]))
                    .get_output_port(), writer.GetInputPort("state"))
    builder.Connect(status_utime(builder) if status_utime else builder.AddSystem(
        ConstantVectorSource([-1.0])).get_output_port(), writer.GetInputPort("status_utime"))
    commands = []
    lcm.Subscribe("COMMAND", lambda data: commands.append(
        np.array(lcmt_iiwa_command.decode(data).joint_position)))
    return builder, writer, commands


def test_a_command_never_moves_a_joint_faster_than_its_velocity_limit():
    lcm = DrakeLcm("memq://")
    target = Q0 + np.array([1.0, -1.0, 0.0, 0.002, 0.5, 0.0, -0.3])
    # One status at the start; the watchdog (5 s) does not trip within the second.
    status_once = lambda b: b.AddSystem(ConstantVectorSource([0.0])).get_output_port()  # noqa: E731 (a one-line reader, named)
    builder, _, commands = _writer(lcm, target, watchdog_s=5.0, status_utime=status_once)
    _, _, status = _simulate(builder, 1.0)
    assert status.reason() != status.ReturnReason.kReachedTerminationCondition
    steps = np.abs(np.diff(np.array([Q0, *commands]), axis=0))
    assert len(commands) >= 190
    assert steps.max() <= 1.5 * 0.005 + 1e-12  # v_max times the period
    assert np.allclose(commands[-1], target)  # and it gets there


def test_the_watchdog_holds_and_stops_with_one_line_naming_the_channel():
    lcm = DrakeLcm("memq://")
    builder, writer, commands = _writer(lcm, Q0 + 0.5, watchdog_s=0.2)
    _diagram, simulator, status = _simulate(builder, 5.0)
    assert status.reason() == status.ReturnReason.kReachedTerminationCondition
    message = " ".join(status.message().split())
    assert "no STATUS for 0.2" in message and "holding the last measured joints" in message
    t = simulator.get_context().get_time()
    assert 0.2 <= t <= 0.2 + 3 * 0.005
    # It moved toward the desired joints until the watchdog, then held the measured ones.
    assert np.allclose(commands[-1], Q0, atol=0.2 * 1.5) and len(commands) >= 40
    link = writer.GetOutputPort("link").Eval(writer.GetMyContextFromRoot(simulator.get_context()))
    assert link[0] == 1.0 and link[1] >= 0.2


def test_the_image_reader_counts_received_missed_and_bad_frames():
    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddSystem(LcmDrain(lcm, 1e-3))
    subscriber = builder.AddSystem(LcmSubscriberSystem.Make("IMAGES", lcmt_image_array, lcm))
    reader = builder.AddSystem(LcmImageReader(width=8, height=6, rate_hz=10.0, offset=0.05))
    builder.Connect(subscriber.get_output_port(), reader.get_input_port())
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    rgba = np.full((6, 8, 4), 200, np.uint8)
    frames = lambda: reader.GetOutputPort("frames").Eval(  # noqa: E731 (a one-line reader, named)
        reader.GetMyContextFromRoot(simulator.get_context()))
    image = lambda: reader.GetOutputPort("color_image").Eval(  # noqa: E731 (a one-line reader, named)
        reader.GetMyContextFromRoot(simulator.get_context())).data
    assert image().max() == 0  # blank before the first
    for k in (0, 1, 2, 5, 6):  # frames 3 and 4 never come
        lcm.Publish("IMAGES", image_message(k / 10.0, compress_image(rgba), "cam").encode())
        simulator.AdvanceTo(k / 10.0 + 0.09)
        if k == 0:
            assert image().min() == 200
    assert list(frames()) == [5, 2, 0]
    wrong = image_message(0.7, compress_image(np.zeros((4, 4, 4), np.uint8)), "cam")
    lcm.Publish("IMAGES", wrong.encode())
    simulator.AdvanceTo(0.79)
    assert list(frames()) == [5, 2, 1] and image().max() == 0


def test_the_station_cameras_render_in_their_own_process_and_drop_what_comes_late():
    """The station's camera process renders the on-board camera at the joints it is given, as
    the loop's own camera does, sends the teach image, drops its fraction of the frames, and
    drops (and counts) a frame asked for while it still renders the last."""

    from conftest import scenario_of

    from tbz_drake.cameras.station_cameras import StationCameras
    from tbz_drake.station import station_scenario

    s = station_scenario(scenario_of("{teacher: !Showing {}, arm: !LcmIiwa {lcm_url: "
                                     "'memq://'}, camera: !LcmImages {}}"))
    device = StationCameras(s, channels={"onboard_camera": "ON", "teacher_camera": "TEACH"},
                            drop_fraction=0.25, seed=1)
    q = s.arm.start_positions()
    messages = []
    for k in range(40):  # one frame at a time, each waited for
        messages += device.frame(k, k / 30.0, q) + device.flush()
    counts = device.counts
    sent, lost, late = counts["onboard_camera"]
    assert late == 0 and sent + lost == 40, counts
    decoded = [(channel, lcmt_image_array.decode(data)) for channel, data in messages]
    onboard = [m for channel, m in decoded if channel == "ON"]
    teach = [m for channel, m in decoded if channel == "TEACH"]
    assert len(onboard) == sent and len(teach) == counts["teacher_camera"][0]
    assert 0.1 < (40 - sent) / 40 < 0.4  # a quarter dropped on purpose
    expected = s.camera.render_at_pose(s, q)[2]
    assert np.array_equal(image_from_message(onboard[-1]), expected)
    taught = s.camera.render_at_pose(s, s.teacher.teach_positions(s))[2]
    assert np.array_equal(image_from_message(teach[0]), taught)
    times = [m.header.utime for m in onboard]
    assert times == sorted(times) and len(set(times)) == len(times)
    device.frame(40, 40 / 30.0, q)
    device.frame(41, 41 / 30.0, q)  # asked while it renders frame 40: late, dropped
    device.flush()
    assert device.counts["onboard_camera"][2] == 1
    assert sum(device.counts["onboard_camera"][:2]) == 42
    device.close()


def test_the_station_ignores_a_command_it_cannot_follow():
    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddSystem(LcmDrain(lcm, 1e-3))
    subscriber = builder.AddSystem(LcmSubscriberSystem.Make("COMMAND", lcmt_iiwa_command, lcm))
    reader = builder.AddSystem(IiwaCommandReader(q_start=Q0, period=2e-3))
    builder.Connect(subscriber.get_output_port(), reader.get_input_port())
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    out = lambda name: reader.GetOutputPort(name).Eval(  # noqa: E731 (a one-line reader, named)
        reader.GetMyContextFromRoot(simulator.get_context()))
    simulator.AdvanceTo(0.01)
    assert np.allclose(out("position"), Q0)  # no command yet: hold the start
    lcm.Publish("COMMAND", command_message(0.01, Q0 + 0.05).encode())
    simulator.AdvanceTo(0.02)
    lcm.Publish("COMMAND", command_message(0.02, np.zeros(6)).encode())  # six joints
    simulator.AdvanceTo(0.03)
    assert np.allclose(out("position"), Q0 + 0.05) and list(out("commands")) == [1, 1]


def test_the_start_check_waits_for_a_status_and_refuses_an_arm_elsewhere():
    arm = LcmIiwa(lcm_url="memq://", start_timeout_s=0.2)
    with pytest.raises(LinkError, match=r"arm: no IIWA_STATUS on memq:// within 0\.2 s; start "
                                        r"the station"):
        wait_for_start(DrakeLcm("memq://"), arm)
    check_start(Q0 + 0.04, Q0, 0.05)
    with pytest.raises(ValueError, match=r"arm: the measured joints are not where the scenario "
                                         r"starts: joint 3 is 0\.300 rad from arm\.q0"):
        check_start(Q0 + np.array([0, 0, 0.3, 0, 0, 0, 0]), Q0, 0.05)


def test_a_scenario_over_lcm_needs_both_halves_and_a_local_bus():
    from conftest import scenario_of

    s = scenario_of("{arm: !LcmIiwa {}, camera: !LcmImages {}}")
    assert s.arm.behind_link and s.camera.over_link and not s.arm.in_process
    for text, match in [
            ("{arm: !LcmIiwa {}}", "camera: an arm behind LCM has no plant"),
            ("{camera: !LcmImages {}}", "camera: images over LCM go with an arm over LCM"),
            ("{arm: !LcmIiwa {watchdog_s: 0.001}, camera: !LcmImages {}}",
             "arm.watchdog_s: must be from 0.01 to 60"),
            ("{arm: !LcmIiwa {command_channel: IIWA_STATUS}, camera: !LcmImages {}}",
             "arm.command_channel: must differ from status_channel"),
            ("{arm: !LcmIiwa {}, camera: !LcmImages {teacher_channel: ONBOARD_CAMERA}}",
             "camera.teacher_channel: must differ from onboard_channel")]:
        with pytest.raises(ValueError, match=match):
            scenario_of(text)


@pytest.mark.alone  # paced to real time
def test_station_and_controller_on_one_bus_close_the_loop():
    """The station and the control diagram, stepped in turn on one in-process bus: the teach
    image crosses the link as the in-process rendered camera sees it, and the arm moves toward
    the teach pose."""
    import time

    from conftest import scenario_of

    from tbz_drake.builder import build_diagram
    from tbz_drake.scene import true_image_errors
    from tbz_drake.station import build_station

    s = scenario_of("{teacher: !Showing {}, arm: !LcmIiwa {lcm_url: 'memq://'}, "
                    "camera: !LcmImages {}, duration: 2.0}")
    lcm = DrakeLcm("memq://")
    station = build_station(s, lcm=lcm)
    station_sim = Simulator(station.diagram)
    station_sim.Initialize()
    built = build_diagram(s, lcm=lcm, start=np.array(s.arm.q0))
    assert not built.diagram.HasSubsystemNamed("plant")  # the control diagram holds no plant
    control_sim = Simulator(built.diagram)
    control_sim.Initialize()
    station.scene.parts["cameras"].wait_ready()  # its process has built its scene
    t, start = 0.0, time.monotonic()
    while t < s.duration - 1e-9:
        t += 0.005
        station_sim.AdvanceTo(t)
        control_sim.AdvanceTo(t)
        time.sleep(max(0.0, start + t - time.monotonic()))  # real time: the cameras keep up
    _, series = built.logs(control_sim.get_context())
    expected, valid, _ = s.camera.stand_in().render_at_pose(
        station.scenario, s.teacher.teach_positions(s))
    assert np.all(valid) and np.allclose(series["p_star"][-1], expected, atol=1e-9)
    q = np.asarray(series["state"])[:, :7]
    before, after = np.sqrt(np.mean(true_image_errors(s, q[[0, -1]]) ** 2, axis=1))
    assert after < 0.25 * before
    report = built.link_report(control_sim.get_context())
    frames = report["onboard_camera"]
    # The camera process renders what it can in time (here 20-40 of the 60 frames).
    assert frames["received"] >= 12 and frames["received"] + frames["missed"] >= 55
    assert frames["bad"] == 0 and report["held"] is False
    assert station.counts(station_sim.get_context())["iiwa_command"][0] >= 300


def test_the_command_line_names_a_missing_arm_and_a_station_without_lcm(tmp_path, capsys):
    from tbz_drake.app.cli import main

    code = main(["run", "diagrams/teach_by_showing_lcm.yaml", "--out", str(tmp_path),
                 "--scenario_text", "{arm: {lcm_url: 'memq://', start_timeout_s: 0.2}}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1] == (
        "tbz-drake: arm: no IIWA_STATUS on memq:// within 0.2 s; start the station "
        "(tbz-drake station) or the driver first")
    code = main(["station", "diagrams/teach_by_showing.yaml"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith(
        "tbz-drake: bad scenario: arm: the station stands in for an arm over LCM; use arm: "
        "!LcmIiwa {}")
    code = main(["station", "diagrams/teach_by_showing_lcm.yaml", "--drop_images", "1.5"])
    assert code == 2 and capsys.readouterr().err.strip() == (
        "tbz-drake: --drop_images: must be from 0 to below 1, got 1.5")
    code = main(["run", "diagrams/teach_by_showing_lcm.yaml", "--meshcat"])
    assert code == 2 and "--meshcat: an arm over LCM has no scene" in capsys.readouterr().err
    code = main(["sweep", "diagrams/teach_by_showing_lcm.yaml", "--runs", "2"])
    assert code == 2 and capsys.readouterr().err.strip() == (
        "tbz-drake: sweep: !LcmIiwa is one arm, in real time, outside this process; sweep an "
        "arm simulated here (arm: !Simulated, !FreeFlying, !FromModel)")
    code = main(["run", "diagrams/teach_by_showing_lcm.yaml", "--camera", "rendered"])
    assert code == 2 and capsys.readouterr().err.strip().startswith(
        "tbz-drake: bad scenario: camera: an arm behind LCM has no plant")
