"""Start the stack's nodes as separate processes, exactly as ``ros2 run``/a launch file would.

The executables are the ones colcon installed under ``install/<pkg>/lib/<pkg>/``; parameters are
passed as ``--ros-args -p name:=value`` (the same names the launch files in ``launch/`` pass).
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from causeway_core.paths import REPO_ROOT

INSTALL = Path(os.environ.get("CAUSEWAY_INSTALL", REPO_ROOT / "ros2_ws" / "install"))


def executable(package: str, name: str) -> Path:
    path = INSTALL / package / "lib" / package / name
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: build the workspace (make setup) first")
    return path


def ros_args(params: dict[str, object], params_file: Path | None = None, enclave: str | None = None) -> list[str]:
    """``--ros-args [--enclave E] [--params-file F] -p k:=v ...`` (overrides after the file, as in
    launch; the enclave is the node's SROS2 identity, ignored unless ROS_SECURITY_ENABLE=true)."""
    args: list[str] = ["--ros-args"]
    if enclave is not None:
        args += ["--enclave", enclave]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    for key, value in params.items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, (list, tuple)):
            text = "[" + ",".join(f"'{v}'" if isinstance(v, str) else str(v) for v in value) + "]"
        else:
            text = str(value)
        if text == "":
            raise ValueError(f"parameter {key!r}: rcl cannot parse an empty value ('-p {key}:='); leave it out "
                             "to keep the node's default")
        args += ["-p", f"{key}:={text}"]
    return args


@dataclass
class NodeProcess:
    name: str
    argv: list[str]
    log_path: Path
    env: dict[str, str] = field(default_factory=lambda: dict(os.environ))
    proc: subprocess.Popen | None = None

    def start(self) -> "NodeProcess":
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "w")
        self.proc = subprocess.Popen(self.argv, stdout=log, stderr=subprocess.STDOUT, env=self.env)
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGINT (rclpy's clean shutdown: files finalised), then SIGTERM, then SIGKILL."""
        if self.proc is None:
            return None
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if self.proc.poll() is not None:
                break
            self.proc.send_signal(sig)
            try:
                self.proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        return self.proc.poll()


def node(package: str, exe: str, params: dict[str, object], log_dir: Path, env=None,
         params_file: Path | None = None, cli_args: list[str] | None = None) -> NodeProcess:
    from causeway_ros.security import ENCLAVES

    argv = [str(executable(package, exe)), *(cli_args or []), *ros_args(params, params_file, ENCLAVES.get(exe))]
    return NodeProcess(exe, argv, log_dir / f"{exe}.log", env=dict(env or os.environ))


def stop_all(nodes: list[NodeProcess]) -> None:
    for n in reversed(nodes):
        n.stop()


def wait_alive(nodes: list[NodeProcess], seconds: float) -> list[str]:
    """Names of nodes that died within ``seconds`` (empty: all alive)."""
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        dead = [n.name for n in nodes if not n.alive()]
        if dead:
            return dead
        time.sleep(0.1)
    return []
