"""Many features, some hidden: with more than 4 the loop drops the hidden ones and goes on with
the visible ones, in every controller, and takes each back when it returns."""

import numpy as np
import pytest
from conftest import run_quietly, scenario_of

#: Markers 1, 5 and 9 hidden over 1.5-3 s (point 1 among them) and 2-4 over 2-2.6 s: 13, then
#: 10 of the 16 visible.
FAULTS = ("camera: !Ideal {faults: [{marker: 1, start: 1.5, end: 3.0}, "
          "{marker: 5, start: 1.5, end: 3.0}, {marker: 9, start: 1.5, end: 3.0}, "
          "{marker: 2, start: 2.0, end: 2.6}, {marker: 3, start: 2.0, end: 2.6}, "
          "{marker: 4, start: 2.0, end: 2.6}]}")


@pytest.mark.parametrize("teacher, controller", [
    ("Zooming", "Tbz"),
    pytest.param("Zooming", "Ibvs", marks=pytest.mark.slow),  # about a minute: 16 features
    ("Showing", "Tbz")])
def test_the_loop_goes_on_through_an_occlusion_and_converges(teacher, controller):
    s = scenario_of(f"teacher: !{teacher} {{}}\nduration: 15.0\ncontroller: !{controller} {{}}\n"
                    f"{FAULTS}", "many_features.yaml")
    r = run_quietly(s)
    t, in_use = np.asarray(r["t"]), np.asarray(r["features_in_use"])
    assert list(r["intervals"]) == ["waiting_for_desired_image"]  # never lost, never degenerate
    assert set(in_use[(t > 1.6) & (t < 1.95)]) == {13}
    assert set(in_use[(t > 2.1) & (t < 2.55)]) == {10}
    assert set(in_use[t > 3.1]) == {16}  # every feature back in use
    assert r["final"]["converged"], r["final"]["verdict"]
    assert r["final"]["status"] == "ok"


def test_with_four_features_a_hidden_one_still_stops_the_arm():
    r = run_quietly(scenario_of("duration: 3.0\ncamera: !Ideal {faults: [{marker: 2, start: 1.5,"
                                " end: 2.0}]}"))
    assert "features_lost" in r["intervals"]
    t, in_use = np.asarray(r["t"]), np.asarray(r["features_in_use"])
    assert set(in_use[(t > 1.6) & (t < 1.95)]) == {0}
