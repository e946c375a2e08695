"""Ctrl-C (SIGINT) and SIGTERM as an exception the commands catch, so that an interrupted run or
sweep writes what it finished, prints one line and exits with ``128 + signal`` (130, 143)."""

import contextlib
import signal


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived (a ``BaseException``, as ``KeyboardInterrupt`` is, so that no
    ``except Exception`` swallows it)."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def exit_code(self):
        """The shell's code for a process ended by this signal: ``128 + signum``."""
        return 128 + self.signum

    @property
    def name(self):
        return signal.Signals(self.signum).name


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
