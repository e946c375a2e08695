"""The station and the controller as two processes, over UDP multicast on loopback inside a
network namespace of their own (``unshare --net``, lo up with multicast, ``224.0.0.0/4``
routed to lo), so that no packet can leave it. Rendered images, real time: each test takes
its scenario's duration and a few seconds (about 100 s together on 2 cores).

Every test runs with both cores kept busy by two other processes it starts (plain busy loops,
bounded in time), as on a loaded machine: the station's arm must keep real time (it renders its
cameras in a process of their own and drops the frames that process cannot render in time),
and the runs must converge all the same."""

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tbz_drake.geometry import pose_error
from tbz_drake.scenario import load_scenario
from tbz_drake.scene import marker_positions, onboard_camera_pose
from tbz_drake.vision.camera import project_points

HERE = Path(__file__).resolve().parent
DIAGRAMS = HERE.parents[1] / "diagrams"
OWN_NETWORK = ("ip link set lo up && ip link set lo multicast on && "
               "ip route add 224.0.0.0/4 dev lo")


def _can_unshare():
    done = subprocess.run(["unshare", "--net", "sh", "-c", OWN_NETWORK], capture_output=True,
                          check=False)
    return done.returncode == 0


pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not _can_unshare(), reason="needs unshare --net (root) and ip, to keep "
                                                  "the LCM traffic inside its own namespace"),
]


#: [s] how long a busy loop runs at most (each test stops its own well before).
BUSY_S = 240


@pytest.fixture(autouse=True)
def busy_cores():
    """Two processes that keep both cores busy for the test's while."""
    loops = [subprocess.Popen([sys.executable, "-c", "import time\n"
                               f"end = time.monotonic() + {BUSY_S}\n"
                               "while time.monotonic() < end:\n    pass\n"])
             for _ in range(2)]
    yield
    for loop in loops:
        loop.kill()
        loop.wait()


def station_realtime_factor(report):
    """The real-time factor the station printed when it stopped."""
    return float(re.search(r"real-time factor (\S+)\)", report["station"]).group(1))


def link_run(scenario, out, *options):
    """:mod:`link_run` in a network namespace of its own; its report."""
    command = shlex.join([sys.executable, str(HERE / "link_run.py"), str(scenario), str(out),
                          *options])
    done = subprocess.run(["unshare", "--net", "bash", "-c", f"{OWN_NETWORK} && {command}"],
                          capture_output=True, text=True, timeout=900, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def image_error_over(results, scenario, seconds):
    """The exact image error [px RMS over the markers] against the recorded desired image at
    each logged pose of the last ``seconds`` of a run."""
    t, q = np.array(results["t"]), np.array(results["q"])
    p_star = np.array(results["desired_pixels"]).reshape(-1, 2)
    p_WM, A = marker_positions(scenario), scenario.A.matrix()
    errors = []
    for q_k in q[t >= t[-1] - seconds]:
        p = project_points(p_WM, onboard_camera_pose(scenario, q_k), A)[0]
        errors.append(np.sqrt(np.mean(np.sum((p - p_star) ** 2, axis=1))))
    return np.array(errors)


def assert_goal_image(results, out):
    """The run in ``out`` at its goal image: over its last 2 s the exact image error under
    1.6x the best any pose can do (the realizability residual)."""
    errors = image_error_over(results, load_scenario(path=out / "scenario.yaml"), 2.0)
    floor = results["truth"]["realizability_residual_px"]
    assert errors.mean() < 1.6 * floor, (errors.mean(), floor)


def test_teach_by_showing_reaches_the_teach_pose_over_lcm(tmp_path):
    report = link_run(DIAGRAMS / "teach_by_showing_lcm.yaml", tmp_path)
    assert report["run_rc"] == 0, report
    results = json.loads((tmp_path / "results.json").read_text())
    distance, angle = pose_error(np.array(results["final"]["X_WC"]),
                                 np.array(results["truth"]["X_WC_teach"]))
    assert distance < 2e-3 and np.degrees(angle) < 0.2, (distance, np.degrees(angle))
    # Frames flowed the whole run: of the 300 the camera process renders what the busy machine
    # leaves it time for (100-150 here), and the station's arm kept real time.
    frames = results["link"]["onboard_camera"]
    assert frames["received"] > 50 and frames["bad"] == 0, frames
    assert "commands" in report["station"] and " 0 ignored" in report["station"]
    assert station_realtime_factor(report) >= 0.95, report["station"]


def test_the_default_teach_by_zooming_run_reaches_the_goal_image_over_lcm(tmp_path):
    """As with images dropped (below), the image over the last 2 s is judged: with 7 or so
    frames a second the twist verdict held in each of 6 runs, but one came within 2x of its
    bound (docs/hardware.md)."""
    report = link_run(DIAGRAMS / "teach_by_zooming_lcm.yaml", tmp_path)
    assert report["run_rc"] in (0, 1), report  # 1: not settled by the twist verdict
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["final"]["status"] == "ok" and results["link"]["held"] is False, report
    assert_goal_image(results, tmp_path)
    assert station_realtime_factor(report) >= 0.95, report["station"]


def test_a_run_reaches_the_goal_image_with_a_fifth_of_the_images_lost_and_counts_them(tmp_path):
    """6-9 on-board frames a second reach the controller here, each a render's time late.
    The run reaches the goal image, but its twist does not always die out: the loop can keep
    swinging slowly about the goal, and then the twist verdict reads not converged (exit 1:
    one CI run; docs/hardware.md). So the test judges the image over the last 2 s, against the
    best any pose can do: 1.04-1.17x in 9 runs beside four busy loops, 1.10-1.38x in the
    swinging runs of the variants tried."""
    report = link_run(DIAGRAMS / "teach_by_zooming_lcm.yaml", tmp_path, "--drop", "0.2")
    assert report["run_rc"] in (0, 1), report  # 1: not settled by the twist verdict
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["final"]["status"] == "ok" and results["link"]["held"] is False, report
    assert_goal_image(results, tmp_path)
    frames = results["link"]["onboard_camera"]
    assert frames["missed"] >= 0.15 * (frames["received"] + frames["missed"]), frames
    assert "dropped" in report["station"] and "dropping 20% of the images" in report["station"]


def test_a_killed_station_makes_the_controller_hold_and_exit_with_one_line(tmp_path):
    report = link_run(DIAGRAMS / "teach_by_zooming_lcm.yaml", tmp_path, "--kill_after", "5")
    assert report["run_rc"] == 3, report
    lines = [line for line in report["run_stderr"].splitlines() if line.startswith("tbz-drake")]
    assert len(lines) == 1 and "no IIWA_STATUS for 0.5" in lines[0], report["run_stderr"]
    results = json.loads((tmp_path / "results.json").read_text())  # what ran is written
    assert results["link"]["held"] is True and not results["final"]["converged"]
    assert results["final"]["stopped"].startswith("no IIWA_STATUS")
    assert results["t"][-1] > 2.0
    # It stops at the watchdog (0.5 s of silence), then writes what ran: 1.4 s after the kill
    # with the test's busy loops alone, up to 1.6 s beside the suite's other worker as well;
    # a controller that did not stop would run on to the scenario's 20 s.
    assert report["exit_after_kill_s"] < 0.5 + 2.5, report["exit_after_kill_s"]
