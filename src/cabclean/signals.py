"""Ctrl-C and SIGTERM as requests a control loop answers between two steps.

The simulator's loop (``sim/trial.py``) and a real arm's (``hardware.py``) both use them: a signal
never cuts a physics step, a command to the robot or a log write in half.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager


class StopRequests:
    """Ctrl-C and SIGTERM as requests that the loop answers between two steps.

    The first asks for a stop (the supervisor retracts with the reason ``interrupted``); a
    second, during that retract, raises KeyboardInterrupt and stops at once. Answering between
    steps, never inside one, keeps a signal from cutting a physics step or a log write in half.
    """

    def __init__(self) -> None:
        self.count = 0

    def handler(self, signum: int, frame: object) -> None:
        self.count += 1
        if self.count > 1:
            raise KeyboardInterrupt


@contextmanager
def signals_as_stop_requests() -> Iterator[StopRequests]:
    requests = StopRequests()
    try:
        previous_term = signal.signal(signal.SIGTERM, requests.handler)
    except ValueError:  # not the main thread: leave signals alone
        yield requests
        return
    # A shell starts background jobs with SIGINT ignored; a trial always answers Ctrl-C.
    previous_int = signal.signal(signal.SIGINT, requests.handler)
    try:
        yield requests
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        signal.signal(signal.SIGINT, previous_int)
