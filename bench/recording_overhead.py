"""Recording overhead on the control loop: loop rate and command latency with and
without the recorder running.

What is measured (all processes on this machine, real DDS between them):
- ``sensors``: the sim_node-like sensor load — two 224x224 rgb8 camera streams at 10 Hz
  (+ camera_info) and /joint_states at 100 Hz (sensor-data QoS).
- ``loop``: a synthetic control loop (the policy node's publishing pattern without the model):
  a wall timer at RATE Hz that, per tick, publishes one JointTrajectory on the arm controller
  topic (header.stamp = send time), one on the gripper topic and a /causeway/status. It logs its
  tick times: achieved rate and period jitter.
- ``driver``: subscribes to the arm trajectories (the controller side) and logs the one-way
  latency receive_time - header.stamp (same host clock).
- then the same with ``python -m causeway_ros.recorder`` recording every DESIGN topic (images at
  every frame, zstd chunks), whose CPU time and bag size are reported too.

Usage: ``python bench/recording_overhead.py [--seconds 10] [--rates 10 30]``; prints a table and
writes JSON to ``--out``. It is a benchmark, not a test: numbers depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _role_sensors(seconds: float) -> None:
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image, JointState

    rclpy.init()
    node = rclpy.create_node("bench_sensors")
    img_pubs = {c: node.create_publisher(Image, f"/camera/{c}/image_raw", qos_profile_sensor_data) for c in ("front", "wrist")}
    info_pubs = {c: node.create_publisher(CameraInfo, f"/camera/{c}/camera_info", qos_profile_sensor_data) for c in ("front", "wrist")}
    js_pub = node.create_publisher(JointState, "/joint_states", qos_profile_sensor_data)
    frame = bytes(os.urandom(224 * 224 * 3 // 4)) * 4  # image-like entropy: partly compressible
    names = [f"joint{i}" for i in range(1, 7)] + ["drive_joint"]

    def cameras() -> None:
        for c in ("front", "wrist"):
            img = Image(height=224, width=224, encoding="rgb8", step=224 * 3, data=frame)
            img.header.stamp = node.get_clock().now().to_msg()
            img_pubs[c].publish(img)
            info_pubs[c].publish(CameraInfo(height=224, width=224))

    def joints() -> None:
        js = JointState(name=names, position=[0.1] * 7)
        js.header.stamp = node.get_clock().now().to_msg()
        js_pub.publish(js)

    node.create_timer(0.1, cameras)
    node.create_timer(0.01, joints)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    rclpy.shutdown()


def _role_loop(seconds: float, rate: float) -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from causeway_msgs.msg import Status

    rclpy.init()
    node = rclpy.create_node("bench_loop")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    arm = node.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory", qos)
    grip = node.create_publisher(JointTrajectory, "/xarm_gripper_traj_controller/joint_trajectory", qos)
    status = node.create_publisher(Status, "/causeway/status", qos)
    ticks: list[float] = []

    def tick() -> None:
        ticks.append(time.monotonic())
        msg = JointTrajectory(joint_names=[f"joint{i}" for i in range(1, 7)],
                              points=[JointTrajectoryPoint(positions=[0.1] * 6)])
        msg.header.stamp = node.get_clock().now().to_msg()
        arm.publish(msg)
        grip.publish(JointTrajectory(joint_names=["drive_joint"], points=[JointTrajectoryPoint(positions=[0.0])]))
        status.publish(Status(mode="causeway", phase="APPROACH", channel_names=["position"], channel_gains=[1.0]))

    node.create_timer(1.0 / rate, tick)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    print(json.dumps({"ticks": ticks}))
    rclpy.shutdown()


def _role_driver(seconds: float) -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory

    rclpy.init()
    node = rclpy.create_node("bench_driver")
    latencies: list[float] = []

    def on_cmd(msg: JointTrajectory) -> None:
        sent = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        latencies.append(time.time() - sent)

    node.create_subscription(JointTrajectory, "/xarm6_traj_controller/joint_trajectory", on_cmd,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    print(json.dumps({"latencies": latencies}))
    rclpy.shutdown()


def _pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(q * (len(values) - 1) + 0.5))]


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _run_case(rate: float, seconds: float, with_recorder: bool, workdir: Path, env: dict) -> dict:
    me = [sys.executable, __file__]
    warmup = 3.0
    sensors = subprocess.Popen([*me, "--role", "sensors", "--seconds", str(seconds + 2 * warmup)], env=env)
    recorder = None
    bag_dir = workdir / f"bag_{int(rate)}"
    if with_recorder:
        recorder = subprocess.Popen([sys.executable, "-m", "causeway_ros.recorder", "--bag-dir", str(bag_dir)],
                                    env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(warmup)
    driver = subprocess.Popen([*me, "--role", "driver", "--seconds", str(seconds + 1.5)], env=env,
                              stdout=subprocess.PIPE, text=True)
    time.sleep(1.0)
    cpu0 = _cpu_seconds(recorder.pid) if recorder else 0.0
    loop = subprocess.run([*me, "--role", "loop", "--seconds", str(seconds), "--rate", str(rate)], env=env,
                          capture_output=True, text=True, timeout=seconds + 60)
    cpu1 = _cpu_seconds(recorder.pid) if recorder else 0.0
    drv_out = driver.communicate(timeout=60)[0]
    bag_bytes = 0
    if recorder:
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=30)
        bag_bytes = sum(p.stat().st_size for p in bag_dir.glob("*.mcap"))
    sensors.wait(timeout=30)
    ticks = json.loads(loop.stdout.strip().splitlines()[-1])["ticks"]
    lat = json.loads(drv_out.strip().splitlines()[-1])["latencies"]
    periods = [b - a for a, b in zip(ticks, ticks[1:])]
    return {
        "rate_hz": rate, "recorder": with_recorder, "seconds": seconds,
        "achieved_rate_hz": (len(ticks) - 1) / (ticks[-1] - ticks[0]),
        "period_p50_ms": 1e3 * statistics.median(periods), "period_p99_ms": 1e3 * _pct(periods, 0.99),
        "period_max_ms": 1e3 * max(periods),
        "latency_p50_ms": 1e3 * statistics.median(lat), "latency_p99_ms": 1e3 * _pct(lat, 0.99),
        "latency_max_ms": 1e3 * max(lat), "commands_received": len(lat), "ticks": len(ticks),
        "recorder_cpu_fraction": (cpu1 - cpu0) / seconds if recorder else 0.0,
        "bag_mb": bag_bytes / 2**20,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--role", choices=("sensors", "loop", "driver"), default=None)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[10.0, 30.0])
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.role == "sensors":
        _role_sensors(args.seconds); return 0
    if args.role == "loop":
        _role_loop(args.seconds, args.rate); return 0
    if args.role == "driver":
        _role_driver(args.seconds); return 0

    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(90 + os.getpid() % 10))
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            for with_recorder in (False, True):
                results.append(_run_case(rate, args.seconds, with_recorder, Path(tmp), env))
    print(f"{'rate':>5} {'recorder':>8} {'achieved':>9} {'period p50/p99/max ms':>24} "
          f"{'latency p50/p99/max ms':>25} {'rec CPU':>8} {'bag MB':>7}")
    for r in results:
        print(f"{r['rate_hz']:5.0f} {str(r['recorder']):>8} {r['achieved_rate_hz']:9.2f} "
              f"{r['period_p50_ms']:8.1f}/{r['period_p99_ms']:6.1f}/{r['period_max_ms']:6.1f} "
              f"{r['latency_p50_ms']:9.2f}/{r['latency_p99_ms']:6.2f}/{r['latency_max_ms']:6.2f} "
              f"{100 * r['recorder_cpu_fraction']:7.1f}% {r['bag_mb']:7.1f}")
    if args.out:
        args.out.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
