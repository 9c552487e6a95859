"""Helpers of the integration tests that start the stack's executables as processes."""

from __future__ import annotations

import subprocess
import time


def spin_until(executor, predicate, timeout: float) -> bool:
    """Spin ``executor`` until ``predicate()`` holds (True) or ``timeout`` seconds pass (False)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        executor.spin_once(timeout_sec=0.05)
        if predicate():
            return True
    return False


def stop(proc: subprocess.Popen) -> None:
    """SIGINT (a node's clean shutdown), then kill after 10 s."""
    proc.send_signal(2)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
