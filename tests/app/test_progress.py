"""The tqdm progress displays: a few whole lines when the stream is not a terminal."""

import io

from tbz_drake.app.progress import SimulationProgress, SweepProgress


class _Context:
    def __init__(self):
        self.t = 0.0

    def get_time(self):
        return self.t


def test_a_run_writes_a_line_a_quarter_off_a_terminal():
    stream = io.StringIO()
    progress, context = SimulationProgress(20.0, stream=stream), _Context()
    for k in range(10001):  # a simulator calls its monitor every step
        context.t = 20.0 * k / 10000
        progress(context)
    progress.finish()
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) == 5, lines
    assert lines[0].startswith("  simulated 0.00 / 20.00 s")
    assert lines[-1].startswith("  simulated 20.00 / 20.00 s")
    assert [line.split()[1] for line in lines] == ["0.00", "5.00", "10.00", "15.00", "20.00"]


def test_a_sweep_writes_a_line_a_tenth_with_its_failures():
    stream = io.StringIO()
    progress = SweepProgress(200, stream=stream)
    for done in range(1, 201):
        progress(done, 200, done // 50)
    progress.finish()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert len(lines) == 11, lines  # the first run, then every 20
    assert lines[0].startswith("  runs 1 / 200, 0 failed")
    assert lines[5].startswith("  runs 100 / 200, 2 failed")
    assert lines[-1].startswith("  runs 200 / 200, 4 failed")
    assert "left]" in lines[0]
