"""SIGINT/SIGTERM during a run: the first stops training at the end of the current iteration (which
is then checkpointed); a second one, or any signal outside training, stops at once (KeyboardInterrupt)
without touching what is on disk; later ones are ignored while the run winds down."""

from __future__ import annotations

import signal
import sys
import threading


class StopRequests:
    def __init__(self) -> None:
        self.soft = threading.Event()  # finish the iteration, checkpoint, stop
        self.hard = threading.Event()  # stop now; the last checkpoint stands
        self.training = False  # whether a first signal may wait for the end of an iteration
        self.signal_name = ""
        self._previous: dict[int, object] = {}

    def __enter__(self) -> "StopRequests":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _handle(self, signum, frame) -> None:
        self.signal_name = signal.Signals(signum).name
        if self.hard.is_set():
            print(f"\n{self.signal_name}: already stopping", file=sys.stderr, flush=True)
            return
        if self.training and not self.soft.is_set():
            self.soft.set()
            print(f"\n{self.signal_name}: stopping after the current iteration and saving a checkpoint "
                  "(send it again to stop at once, losing that iteration)", file=sys.stderr, flush=True)
            return
        self.soft.set()
        self.hard.set()
        raise KeyboardInterrupt
