"""Backing out when a feature leaves the image (``recovery: !BackOut {}``): the memory's rules
on their own, and the system in a run whose markers leave the view."""

import numpy as np
import pytest

from tbz_drake.control import back_out
from tbz_drake.signals import STATUS

OK, LOST = STATUS["ok"], STATUS["features_lost"]


def twist(k):
    return np.full(6, float(k))


def test_ok_frames_are_remembered_and_a_lost_one_plays_them_back_newest_first_negated():
    memory = back_out.initial_memory(3)
    for k in (1, 2, 3, 4):  # four ok frames into a memory of three: 1 is forgotten
        assert np.array_equal(back_out.command(memory, twist(k)), twist(k))
        memory = back_out.step(memory, twist(k), OK, max_recoveries=2)
    played = []
    for _ in range(4):
        memory = back_out.step(memory, np.zeros(6), LOST, max_recoveries=2)
        played.append(back_out.command(memory, np.zeros(6))[0])
    # 4, 3, 2 retraced, then the memory is spent and the controller's (zero) twist passes
    assert played == [-4.0, -3.0, -2.0, 0.0]
    assert not back_out.is_backing(memory)


def test_backing_ends_when_the_features_are_seen_again_and_the_path_is_forgotten():
    memory = back_out.initial_memory(5)
    for k in (1, 2, 3):
        memory = back_out.step(memory, twist(k), OK, max_recoveries=2)
    memory = back_out.step(memory, np.zeros(6), LOST, max_recoveries=2)
    assert back_out.is_backing(memory) and back_out.command(memory, twist(9))[0] == -3.0
    memory = back_out.step(memory, twist(7), OK, max_recoveries=2)  # every feature seen
    assert np.array_equal(back_out.command(memory, twist(7)), twist(7))
    # lost again at once: nothing of the old path is left to retrace, so the arm holds
    memory = back_out.step(memory, np.zeros(6), LOST, max_recoveries=2)
    assert not back_out.is_backing(memory)


def test_after_max_recoveries_a_lost_feature_holds_the_arm():
    memory = back_out.initial_memory(4)
    for _ in range(2):
        memory = back_out.step(memory, twist(1), OK, max_recoveries=1)
        memory = back_out.step(memory, np.zeros(6), LOST, max_recoveries=1)
        memory = back_out.step(memory, twist(1), OK, max_recoveries=1)
    memory = back_out.step(memory, np.zeros(6), LOST, max_recoveries=1)
    assert not back_out.is_backing(memory) and memory[3] == 1.0


def test_other_statuses_neither_start_backing_nor_are_remembered():
    memory = back_out.initial_memory(2)
    for status in (STATUS["waiting_for_desired_image"], STATUS["degenerate"]):
        memory = back_out.step(memory, twist(5), status, max_recoveries=3)
    assert memory[2] == 0.0 and not back_out.is_backing(memory)


def test_a_feature_has_left_the_image_only_if_it_was_last_seen_near_the_edge():
    p_last = np.array([[320.0, 240.0], [630.0, 100.0], [100.0, 5.0]])
    seen_last = np.array([1.0, 1.0, 1.0])
    assert not back_out.left_the_image(p_last, seen_last, [0, 1, 1], 640, 480, 30)  # inside
    assert back_out.left_the_image(p_last, seen_last, [1, 0, 1], 640, 480, 30)  # right edge
    assert back_out.left_the_image(p_last, seen_last, [1, 1, 0], 640, 480, 30)  # top edge
    assert not back_out.left_the_image(p_last, seen_last, [1, 1, 1], 640, 480, 30)  # all seen
    assert not back_out.left_the_image(p_last, [1, 0, 1], [1, 0, 1], 640, 480, 30)  # gone before
    memory = back_out.step(back_out.initial_memory(3), twist(1), OK, max_recoveries=3)
    assert not back_out.is_backing(back_out.step(memory, twist(0), LOST, 3, left=False))


def test_a_run_whose_markers_leave_the_view_backs_out_and_says_so():
    """A desired image turned by 170 deg: the markers leave the view on the way. Each time the
    arm retraces its motion until they are all seen again (so each backing-out stretch ends
    where a features_lost stretch does), three times, and then holds as before; the reason
    says so. With ``!Hold`` the first loss is the last."""
    from tbz_drake.scenario import load_scenario
    from tbz_drake.simulation import simulate

    text = "{teacher: !Zooming {X_WF: {rpy_deg: [180, 0, 260]}}, duration: 4%s}"
    backed = simulate(scenario=load_scenario(text=text % ""))
    held = simulate(scenario=load_scenario(text=text % ", recovery: !Hold {}"))
    spans, lost = backed["intervals"]["backing_out"], backed["intervals"]["features_lost"]
    assert len(spans) == 3 and len(lost) == 4
    for (start, end), (lost_start, lost_end) in zip(spans, lost, strict=False):
        assert start == lost_start and end <= lost_end + 1e-9
    assert backed["final"]["reason"].endswith("after backing out 3 times")
    assert len(held["intervals"]["features_lost"]) == 1
    assert "backing_out" not in held["intervals"]
    t = np.asarray(backed["t"])
    start = lost[-1][0]
    assert np.abs(np.asarray(backed["qdot"]))[t > start + 1.0].max() < 1e-3  # held at the end


def test_a_bad_recovery_is_refused_with_its_field_named():
    from tbz_drake.scenario import load_scenario

    for text, message in (("{recovery: !BackOut {memory_s: 0}}",
                           "recovery.memory_s: must be above 0 and at most 60 s"),
                          ("{recovery: !BackOut {max_recoveries: -1}}",
                           "recovery.max_recoveries: must be an integer >= 0"),
                          ("{recovery: !Retry {}}", "recovery: unknown type !Retry")):
        with pytest.raises(ValueError, match=message):
            load_scenario(text=text)
