"""Child processes that do not outlive the command that started them."""

from __future__ import annotations

import os
import signal
import sys


def die_with_parent(parent: int):
    """A preexec_fn that has the kernel send SIGTERM to the child when ``parent`` dies, however it
    dies (SIGKILL included): the training then saves its checkpoint and exits, and the next
    ``replicate`` resumes it. Linux only (prctl PR_SET_PDEATHSIG); elsewhere it does nothing."""
    def arm() -> None:
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            return
        if os.getppid() != parent:  # the parent died before the signal was armed
            os._exit(130)

    return arm if sys.platform.startswith("linux") else None
