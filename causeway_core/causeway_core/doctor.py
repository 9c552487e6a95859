"""``causeway doctor``: what a user on a fresh robot PC needs to know, in a few seconds.

Every check runs in its own subprocess with a time limit (a broken EGL driver or DDS setup can
hang or crash a process; the doctor must still report). Checks run concurrently. Each failure
prints what to do about it; the exit code is non-zero when any check fails.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from causeway_core.paths import REPO_ROOT

WORKSPACE_INSTALL = REPO_ROOT / "ros2_ws" / "install"


@dataclass(frozen=True)
class Check:
    name: str
    code: str  # Python source run in a child interpreter; prints one line of detail on success
    advice: str  # what to do when it fails
    timeout_s: float = 30.0
    env: dict[str, str] | None = None  # extra environment for the child


@dataclass(frozen=True)
class Result:
    check: Check
    ok: bool
    detail: str
    seconds: float


_PYTHON = Check(
    "python",
    "import sys; v=sys.version_info; assert v[:2]==(3,12), f'Python {v[0]}.{v[1]}, need 3.12';"
    "print(sys.version.split()[0], sys.executable)",
    "Use Python 3.12 (ROS 2 Jazzy's): `make setup` creates .venv from pyenv 3.12.1 or python3.12.",
)

_TORCH = Check(
    "torch",
    "import torch; cuda=torch.cuda.is_available();"
    "dev=torch.cuda.get_device_name(0) if cuda else 'CPU only';"
    "print(f'torch {torch.__version__}, CUDA available: {cuda} ({dev})')",
    "Install the pinned torch (`make setup`). On the robot PC a CUDA GPU is needed for pi05 "
    "at control rate: check `nvidia-smi` and run the container with `--gpus all`.",
)

_LEROBOT = Check(
    "lerobot offline",
    "import os; os.environ['HF_HUB_OFFLINE']='1';"
    "import lerobot; from lerobot.policies.pi05.configuration_pi05 import PI05Config;"
    "from lerobot.policies.act.configuration_act import ACTConfig;"
    "print('lerobot', lerobot.__version__, '(pi05, act configs import offline)')",
    "Install lerobot==0.6.1 (`make setup`); set HF_HUB_OFFLINE=1 so nothing reaches for the hub.",
    timeout_s=60,
)

_MUJOCO = Check(
    "mujoco EGL render",
    textwrap.dedent(
        """
        import os
        gl = os.environ.get('MUJOCO_GL')
        assert gl == 'egl', f'MUJOCO_GL={gl!r}; headless rendering needs MUJOCO_GL=egl'
        import mujoco, numpy as np
        xml = '''<mujoco><worldbody><light pos="0 0 2"/>
          <geom type="box" size=".1 .1 .1" rgba="1 0 0 1"/>
          <camera name="c" pos="0 -0.6 0.3" xyaxes="1 0 0 0 0.45 0.9"/></worldbody></mujoco>'''
        m = mujoco.MjModel.from_xml_string(xml); d = mujoco.MjData(m); mujoco.mj_forward(m, d)
        with mujoco.Renderer(m, 64, 64) as r:
            r.update_scene(d, camera='c'); img = r.render()
        assert img.shape == (64, 64, 3) and img.std() > 1.0, 'rendered frame is blank'
        print(f'mujoco {mujoco.__version__}, one 64x64 frame via EGL, red px {(img[...,0]>150).sum()}')
        """
    ),
    "Set MUJOCO_GL=egl before starting (scripts/env.sh does) and install an EGL driver "
    "(libegl1; NVIDIA's on a GPU PC, Mesa's libegl-mesa0 otherwise).",
)

_DDS = Check(
    "DDS loopback",
    textwrap.dedent(
        """
        import os, subprocess, sys, time
        import rclpy
        from std_msgs.msg import String
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        pub_code = '''
        import rclpy, time
        from std_msgs.msg import String
        rclpy.init(); n = rclpy.create_node("causeway_doctor_pub")
        p = n.create_publisher(String, "/causeway_doctor/ping", 10)
        for i in range(100):
            m = String(); m.data = "ping"; p.publish(m); time.sleep(0.05)
        '''
        child = subprocess.Popen([sys.executable, '-c', pub_code.replace('\\n        ', '\\n')])
        rclpy.init(); node = rclpy.create_node('causeway_doctor_sub'); got = []
        node.create_subscription(String, '/causeway_doctor/ping', lambda m: got.append(m.data), 10)
        t0 = time.monotonic()
        while not got and time.monotonic() - t0 < 8:
            rclpy.spin_once(node, timeout_sec=0.1)
        child.kill(); child.wait()
        assert got, 'no message crossed between two processes within 8 s'
        print(f'std_msgs/String crossed processes in {time.monotonic()-t0:.2f} s '
              f'(ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID","0")}, rmw={os.environ.get("RMW_IMPLEMENTATION","default")})')
        """
    ),
    "Source scripts/env.sh (venv + colcon install); keep ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "
    "for a single PC, or SUBNET with the robot PC and the arm on one network; check no firewall "
    "blocks UDP 7400-7600.",
    env={"ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID") or str(50 + os.getpid() % 50)},
)

_PINOCCHIO = Check(
    "pinocchio xArm 6",
    textwrap.dedent(
        """
        import pinocchio as pin
        from causeway_core.kinematics import default_urdf_path
        path = default_urdf_path()
        model = pin.buildModelFromUrdf(str(path))
        names = [model.names[i] for i in range(1, model.njoints)]
        missing = [j for j in ['joint1','joint2','joint3','joint4','joint5','joint6'] if j not in names]
        assert not missing, f'URDF {path} lacks {missing}'
        print(f'pin {pin.__version__}: {path.name}, {model.nq} dof')
        """
    ),
    "Install pin==4.1.0 (`make setup`) and keep hardware_config/urdf/ with the xArm 6 "
    "description next to causeway_core (or set CAUSEWAY_HARDWARE_CONFIG).",
)

_COLCON = Check(
    "colcon install",
    textwrap.dedent(
        f"""
        import os, pathlib
        install = pathlib.Path({str(WORKSPACE_INSTALL)!r})
        assert (install / 'setup.sh').is_file(), f'no colcon install at {{install}}'
        exes = ['causeway_ros/lib/causeway_ros/policy_node', 'sim_bridge/lib/sim_bridge/sim_node']
        missing = [e for e in exes if not (install / e).exists()]
        assert not missing, f'missing executables: {{missing}}'
        from causeway_msgs.msg import Status, ObjectPoses
        print(f'{{install}}: causeway_msgs imports, {{len(exes)}} node executables')
        """
    ),
    "Build the workspace (`make setup`, i.e. colcon build in ros2_ws/) and source "
    "scripts/env.sh so the install is on PYTHONPATH / LD_LIBRARY_PATH.",
)

CHECKS: tuple[Check, ...] = (_PYTHON, _TORCH, _LEROBOT, _MUJOCO, _DDS, _PINOCCHIO, _COLCON)


def run_check(check: Check) -> Result:
    env = dict(os.environ)
    env.update(check.env or {})
    t0 = time.monotonic()
    try:
        proc = subprocess.run(
            [sys.executable, "-c", check.code],
            capture_output=True,
            text=True,
            timeout=check.timeout_s,
            env=env,
        )
    except subprocess.TimeoutExpired:
        return Result(check, False, f"timed out after {check.timeout_s:.0f} s", time.monotonic() - t0)
    seconds = time.monotonic() - t0
    if proc.returncode == 0:
        lines = proc.stdout.strip().splitlines()
        return Result(check, True, lines[-1] if lines else "ok", seconds)
    err = proc.stderr.strip().splitlines()
    reason = err[-1] if err else f"exit code {proc.returncode}"
    return Result(check, False, reason, seconds)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="causeway doctor", description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", help="run only these checks (by name)")
    args = parser.parse_args(argv)
    checks = [c for c in CHECKS if not args.only or c.name in args.only]
    with ThreadPoolExecutor(max_workers=len(checks)) as pool:
        results = list(pool.map(run_check, checks))
    width = max(len(c.name) for c in checks)
    for r in results:
        mark = "ok  " if r.ok else "FAIL"
        print(f"[{mark}] {r.check.name:<{width}}  {r.detail}  ({r.seconds:.1f} s)")
        if not r.ok:
            print(f"       -> {r.check.advice}")
    failed = [r for r in results if not r.ok]
    print(f"doctor: {len(results) - len(failed)} of {len(results)} checks ok")
    return 1 if failed else 0
