"""Helpers of the integration tests that start the stack's executables as processes."""

from __future__ import annotations

import subprocess
import time
from contextlib import contextmanager
from pathlib import Path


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


@contextmanager
def running(commands: dict[str, list[str]], env: dict, log_dir: Path):
    """Start each command (name -> argv) with its output in ``log_dir/<name>.log``; yield
    {name: Popen}; stop them all (SIGINT) and close the logs on the way out."""
    logs = {name: open(Path(log_dir) / f"{name}.log", "w") for name in commands}
    procs = {}
    try:
        for name, argv in commands.items():
            procs[name] = subprocess.Popen(argv, env=env, stdout=logs[name], stderr=subprocess.STDOUT)
        yield procs
    finally:
        for proc in procs.values():
            stop(proc)
        for log in logs.values():
            log.close()
