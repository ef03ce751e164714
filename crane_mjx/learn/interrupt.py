"""Ctrl-C during a training: stop at the next evaluation, whatever runs inside the jitted loop.

Python runs signal handlers in the main thread between bytecodes. Under the native back-end the main
thread spends the epoch inside XLA, which calls back into Python (``jax.pure_callback``) for every physics
step, so the handler runs *inside a callback*: the default handler's ``KeyboardInterrupt`` is then either
lost or turned into ``ValueError: INTERNAL: CpuCallback error`` by the callback machinery (both seen with
jax 0.9.2), and the training goes on or dies with a traceback instead of stopping with its summary.

So while ``ppo.train`` runs, SIGINT only sets a flag; ``Logger.progress_fn`` raises ``StopRequested`` after
the next evaluation has saved its checkpoint. A second Ctrl-C restores the default action and re-sends
the signal: the process ends at once (exit status 130 from the shell), keeping the last checkpoint, which
every file write being atomic leaves intact.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading


class StopRequested(Exception):
    """Raised out of the training loop at the first evaluation after a Ctrl-C."""


FIRST_MESSAGE = "Ctrl-C: stopping after the next evaluation (its checkpoint is kept); press Ctrl-C again to stop now"


class InterruptFlag:
    """Set by the first SIGINT while ``deferred()`` is active; the second one stops the process."""

    def __init__(self):
        self._event = threading.Event()

    def is_set(self) -> bool:
        return self._event.is_set()

    def _handle(self, signum, frame):
        if self._event.is_set():
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            print("Ctrl-C again: stopping now; the last checkpoint stays", file=sys.stderr, flush=True)
            os.kill(os.getpid(), signal.SIGINT)
            return
        self._event.set()
        print(f"\n{FIRST_MESSAGE}", file=sys.stderr, flush=True)

    @contextlib.contextmanager
    def deferred(self):
        """Install the flag handler for the duration of the block (main thread only: signal handlers can
        be set nowhere else, and a library caller that installed its own handler keeps it)."""
        if (
            threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
        ):
            yield self
            return
        previous = signal.signal(signal.SIGINT, self._handle)
        try:
            yield self
        finally:
            signal.signal(signal.SIGINT, previous)
