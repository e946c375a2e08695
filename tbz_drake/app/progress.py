"""Progress displays of a run and of a sweep, drawn by tqdm.

On a terminal tqdm redraws one bar in place (rate, elapsed time, ETA). Elsewhere (a log file, CI,
a pipe) the same bar is written as a few whole lines instead of hundreds of carriage-return
redraws: a run every quarter of its duration, a sweep every tenth of its runs.
"""

import sys

from tqdm import tqdm


class _Lines:
    """A file-like wrapper that turns tqdm's in-place redraws into whole lines."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        text = text.replace("\r", "").rstrip("\n")
        if text.strip():
            self._stream.write(text.rstrip() + "\n")

    def flush(self):
        self._stream.flush()


def _bar(total, stream, desc, unit, tty_format, line_format):
    stream = sys.stderr if stream is None else stream
    tty = bool(getattr(stream, "isatty", lambda: False)())
    bar = tqdm(total=total, desc=desc, unit=unit, file=stream if tty else _Lines(stream),
               bar_format=tty_format if tty else line_format, dynamic_ncols=tty,
               mininterval=0.1 if tty else float("inf"), leave=tty, ascii=not tty, delay=1e-6)
    return bar, tty


class SimulationProgress:
    """A ``Simulator`` monitor that shows simulated time against ``duration`` [s]."""

    def __init__(self, duration, stream=None):
        self.duration = float(duration)
        self._bar, self._tty = _bar(
            self.duration, stream, "  simulating", "s",
            "{desc} {percentage:3.0f}%|{bar}| {n:.2f} / {total:.2f} s "
            "[{elapsed}<{remaining}, {rate_fmt}]",
            "  simulated {n:.2f} / {total:.2f} s [{elapsed} elapsed]")
        self._last_quarter = -1

    def __call__(self, context):
        t = min(context.get_time(), self.duration)
        self._bar.update(t - self._bar.n)
        if not self._tty:
            quarter = int(4 * t / self.duration) if self.duration > 0 else 4
            if quarter > self._last_quarter:
                self._last_quarter = quarter
                self._bar.refresh()
        return None  # continue

    def finish(self):
        self._bar.close()


class SweepProgress:
    """``progress(done, total, failed)`` for :func:`tbz_drake.app.sweep.execute`: runs done,
    failures, rate and ETA."""

    def __init__(self, total, stream=None):
        self.total = int(total)
        self._bar, self._tty = _bar(
            self.total, stream, "  runs", "run",
            "{desc} {n_fmt}/{total_fmt} |{bar}|{postfix} [{elapsed}<{remaining}, {rate_fmt}]",
            "  runs {n_fmt} / {total_fmt}{postfix} [{elapsed} elapsed, {remaining} left]")
        self._bar.set_postfix_str("0 failed", refresh=False)
        self._last_tenth = -1

    def __call__(self, done, total, failed):
        self._bar.set_postfix_str(f"{failed} failed", refresh=False)
        self._bar.update(done - self._bar.n)
        if not self._tty:
            tenth = 10 * done // max(total, 1)
            if tenth > self._last_tenth:
                self._last_tenth = tenth
                self._bar.refresh()

    def finish(self):
        self._bar.close()
