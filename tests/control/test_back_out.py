"""Backing out when a feature leaves the image (``recovery: !BackOut {}``): the memory's rules
on their own, and the system in a run whose markers leave the view."""

import numpy as np
import pytest

from tbz_drake.control import back_out
from tbz_drake.signals import STATUS

OK, LOST = STATUS["ok"], STATUS["features_lost"]


def pose(k):
    """The flange at x = k [m], turned k * 0.1 rad about z."""
    c, s_ = np.cos(0.1 * k), np.sin(0.1 * k)
    X = np.eye(4)
    X[:3, :3] = [[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]
    X[0, 3] = float(k)
    return X


def test_ok_frames_are_remembered_and_a_lost_one_leads_back_through_them_newest_first():
    memory = back_out.initial_memory(3)
    for k in (1, 2, 3, 4):  # four ok frames into a memory of three: 1 is forgotten
        assert np.array_equal(back_out.command(memory, np.ones(6), pose(k), 0.1, 1.0),
                              np.ones(6))  # passing through
        memory = back_out.step(memory, pose(k), OK, max_recoveries=2, speed=1.0)
    targets = []
    for _ in range(4):
        memory = back_out.step(memory, pose(5), LOST, max_recoveries=2, speed=1.0)
        if back_out.is_backing(memory):
            targets.append(back_out.target_pose(memory)[1][0])
    assert targets == [4.0, 3.0, 2.0]  # then the memory is spent: the arm holds
    assert not back_out.is_backing(memory)


def test_the_backing_twist_leads_the_flange_to_the_remembered_pose():
    memory = back_out.initial_memory(2)
    memory = back_out.step(memory, pose(1), OK, max_recoveries=1)
    memory = back_out.step(memory, pose(2), LOST, max_recoveries=1, speed=0.5)
    w_E, v_E = np.split(back_out.command(memory, None, pose(2), 0.1, 0.5), 2)
    # from x = 2 (turned 0.2 rad) to x = 1 (0.1 rad) in 0.1 / 0.5 s, in E's coordinates
    assert np.allclose(w_E, [0.0, 0.0, -0.5])
    assert np.allclose(pose(2)[:3, :3] @ v_E, [-5.0, 0.0, 0.0])
    # at half speed each remembered pose is the target for two frames
    memory = back_out.step(memory, pose(2), LOST, max_recoveries=1, speed=0.5)
    assert back_out.is_backing(memory) and back_out.target_pose(memory)[1][0] == 1.0


def test_backing_ends_when_the_features_are_seen_again_and_the_path_is_forgotten():
    memory = back_out.initial_memory(5)
    for k in (1, 2, 3):
        memory = back_out.step(memory, pose(k), OK, max_recoveries=2)
    memory = back_out.step(memory, pose(4), LOST, max_recoveries=2)
    assert back_out.is_backing(memory)
    memory = back_out.step(memory, pose(3), OK, max_recoveries=2)  # every feature seen
    assert not back_out.is_backing(memory)
    assert np.array_equal(back_out.command(memory, np.ones(6), pose(3), 0.1, 0.5), np.ones(6))
    # lost again at once: nothing of the old path is left to retrace, so the arm holds
    memory = back_out.step(memory, pose(4), LOST, max_recoveries=2)
    assert not back_out.is_backing(memory)


def test_after_max_recoveries_a_lost_feature_holds_the_arm():
    memory = back_out.initial_memory(4)
    for _ in range(2):
        memory = back_out.step(memory, pose(1), OK, max_recoveries=1)
        memory = back_out.step(memory, pose(2), LOST, max_recoveries=1)
        memory = back_out.step(memory, pose(1), OK, max_recoveries=1)
    memory = back_out.step(memory, pose(2), LOST, max_recoveries=1)
    assert not back_out.is_backing(memory) and memory[3] == 1.0


def test_other_statuses_neither_start_backing_nor_are_remembered():
    memory = back_out.initial_memory(2)
    for status in (STATUS["waiting_for_desired_image"], STATUS["degenerate"]):
        memory = back_out.step(memory, pose(5), status, max_recoveries=3)
    assert memory[2] == 0.0 and not back_out.is_backing(memory)


def test_a_feature_has_left_the_image_only_if_it_was_last_seen_near_the_edge():
    p_last = np.array([[320.0, 240.0], [630.0, 100.0], [100.0, 5.0]])
    seen_last = np.array([1.0, 1.0, 1.0])
    assert not back_out.left_the_image(p_last, seen_last, [0, 1, 1], 640, 480, 30)  # inside
    assert back_out.left_the_image(p_last, seen_last, [1, 0, 1], 640, 480, 30)  # right edge
    assert back_out.left_the_image(p_last, seen_last, [1, 1, 0], 640, 480, 30)  # top edge
    assert not back_out.left_the_image(p_last, seen_last, [1, 1, 1], 640, 480, 30)  # all seen
    assert not back_out.left_the_image(p_last, [1, 0, 1], [1, 0, 1], 640, 480, 30)  # gone before
    memory = back_out.step(back_out.initial_memory(3), pose(1), OK, max_recoveries=3)
    assert not back_out.is_backing(back_out.step(memory, pose(2), LOST, 3, left=False))


def test_a_run_whose_markers_leave_the_view_backs_out_and_says_so():
    """A desired image turned by 170 deg: the markers leave the view on the way. Each time the
    flange is led back through its poses until they are all seen again (so each backing-out
    stretch is a features_lost stretch), three times, and then it holds as before; the reason
    says so. With ``!Hold`` the first loss is the last."""
    from tbz_drake.scenario import load_scenario
    from tbz_drake.simulation import simulate

    text = "{teacher: !Zooming {X_WF: {rpy_deg: [180, 0, 260]}}, duration: 4%s}"
    backed = simulate(scenario=load_scenario(text=text % ""))
    held = simulate(scenario=load_scenario(text=text % ", recovery: !Hold {}"))
    spans, lost = backed["intervals"]["backing_out"], backed["intervals"]["features_lost"]
    assert len(spans) == 3 and len(lost) == 4
    for span, lost_span in zip(spans, lost, strict=False):
        assert span == lost_span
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
                          ("{recovery: !BackOut {speed: 2}}",
                           "recovery.speed: must be above 0 and at most 1"),
                          ("{recovery: !Retry {}}", "recovery: unknown type !Retry")):
        with pytest.raises(ValueError, match=message):
            load_scenario(text=text)
