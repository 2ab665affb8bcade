"""Clean stops on SIGINT (Ctrl-C) and SIGTERM: a request the long-running loops look at.

Two ways a command ends on a signal, both without a traceback and with the exit code of the signal
(128 + its number: 130 for SIGINT, 143 for SIGTERM):

* a loop that can stop between steps (the flight loop between frames, a job runner between jobs) runs
  inside :func:`stop_on_signals`: the first signal sets :class:`StopRequest` (``stop.reason``), the loop
  sees it at its next step boundary, finishes the step and writes what it has; a second signal while it
  winds down raises :class:`Interrupted` at once (a user who insists);
* a computation that cannot look (one long library call) runs inside :func:`interrupt_on_signals`: the
  signal raises :class:`Interrupted` where the code is, and what was finished before is kept by its
  caches (files written atomically).
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Interrupted", "StopRequest", "stop_on_signals", "interrupt_on_signals", "exit_code",
           "SIGNAL_NAMES"]

SIGNAL_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}
_DESCRIBE = {signal.SIGINT: "SIGINT (Ctrl-C)", signal.SIGTERM: "SIGTERM"}


class Interrupted(BaseException):
    """A stop signal ended the computation where it was (a ``BaseException``, like ``KeyboardInterrupt``:
    ``except Exception`` does not swallow it). ``signum`` is the signal."""

    def __init__(self, signum: int):
        super().__init__(f"interrupted by {_DESCRIBE.get(signum, signum)}")
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        return exit_code(self.signum)


def exit_code(signum: int) -> int:
    """The shell's exit code of a process ended by ``signum``: 128 + its number."""
    return 128 + int(signum)


class StopRequest:
    """A request to stop at the next step boundary: falsy until :meth:`request` (a signal, or code)."""

    def __init__(self):
        self.signum: int | None = None
        self.reason: str | None = None

    def request(self, reason: str, signum: int | None = None) -> None:
        if self.reason is None:
            self.reason = reason
            self.signum = signum

    def __bool__(self) -> bool:
        return self.reason is not None

    @property
    def exit_code(self) -> int:
        """130 / 143 for SIGINT / SIGTERM, 1 for a stop requested by code."""
        return exit_code(self.signum) if self.signum is not None else 1


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def stop_on_signals(stop: StopRequest | None = None, signals=(signal.SIGINT, signal.SIGTERM)):
    """Within the block SIGINT and SIGTERM set ``stop`` (yielded; a new :class:`StopRequest` if None)
    instead of raising; a second signal raises :class:`Interrupted`. The previous handlers come back at
    the end. Outside the main thread (where Python cannot take signals) it only yields the request."""
    stop = StopRequest() if stop is None else stop
    if not _main_thread():
        yield stop
        return

    def handler(signum, frame):
        if stop:
            raise Interrupted(signum)
        stop.request(f"{_DESCRIBE.get(signum, signum)} received", signum)

    old = {s: signal.signal(s, handler) for s in signals}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextlib.contextmanager
def interrupt_on_signals(signals=(signal.SIGINT, signal.SIGTERM)):
    """Within the block SIGINT and SIGTERM raise :class:`Interrupted` (SIGTERM otherwise kills Python
    without unwinding: no ``finally``, no cache flush). The previous handlers come back at the end."""
    if not _main_thread():
        yield
        return

    def handler(signum, frame):
        raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in signals}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
