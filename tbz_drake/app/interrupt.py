"""Ctrl-C (SIGINT) and SIGTERM as an exception the commands catch, so that an interrupted run or
sweep writes what it finished, prints one line and exits with ``128 + signal`` (130, 143)."""

import contextlib
import signal

from tbz_drake.simulation import Interrupted

__all__ = ["Interrupted", "interruptible"]


@contextlib.contextmanager
def interruptible():
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread."""
    def handler(signum, frame):
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)
