"""A fake xArm + cameras on DDS, in the test process (for the policy node's integration tests)."""

from __future__ import annotations

import time

import numpy as np

HOME_Q = [0.0, -0.63153, -0.83315, 0.0, 1.46468, 0.0]  # hardware_config/config/robot.yaml home


class FakeRobot:
    """Publishes what the arm and cameras would (joint states 50 Hz, images + objects 10 Hz) from
    the test process, with switches to make any input go stale; records what the node sends.

    ``sim_clock``: as sim_node, also publishes ``/clock`` (from ``sim_time`` s, advanced 0.02 s per
    tick) and stamps everything on it; ``clock_running`` False stalls it — a frozen sim publishes
    nothing at all — and assigning ``sim_time`` restarts it elsewhere (a sim restarted at 0)."""

    def __init__(self, q=HOME_Q, sim_clock: bool = False):
        import rclpy
        import rclpy.executors
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import Image, JointState
        from std_msgs.msg import String
        from trajectory_msgs.msg import JointTrajectory

        from causeway_msgs.msg import ObjectPoses, Status

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("fake_robot", context=self.ctx)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.q = np.array(q, dtype=float)
        self.publish = {"joints": True, "front": True, "wrist": True, "objects": True}
        self.joint_stamp_offset_s = 0.0  # < 0: /joint_states stamped that far in the past (a replayed bag)
        self.image_stamp_offset_s = 0.0  # < 0: camera frames stamped that far in the past (frames delivered late)
        # not None: object poses carry ObjectPoses.measured stamps this far from now (tag_localizer;
        # < 0: last seen that long ago); None: no measured stamps (ground truth, a scene file)
        self.objects_measured_offset_s: float | None = None
        # malformed messages in place of the good ones: joints "nan" | "names" (joint3 missing) |
        # "lengths" (fewer positions than names); images "size" (data shorter than height*step) |
        # "encoding" (mono16)
        self.corrupt: dict[str, str | None] = {"joints": None, "images": None}
        self.sim_clock = sim_clock
        self.sim_time = 100.0  # s on /clock (sim_clock only)
        self.clock_running = True
        self.arm_cmds: list[tuple[float, object]] = []
        self.arm_q: list[np.ndarray] = []  # self.q at each command's receipt
        self.statuses: list = []
        if sim_clock:
            from rosgraph_msgs.msg import Clock

            self.clock_pub = self.node.create_publisher(Clock, "/clock", 10)
        self.joint_pub = self.node.create_publisher(JointState, "/joint_states", qos_profile_sensor_data)
        self.image_pubs = {c: self.node.create_publisher(Image, f"/camera/{c}/image_raw", qos_profile_sensor_data)
                           for c in ("front", "wrist")}
        self.objects_pub = self.node.create_publisher(ObjectPoses, "/causeway/objects", 10)
        self.instruction_pub = self.node.create_publisher(String, "/causeway/instruction", reliable)
        self.node.create_subscription(JointTrajectory, "/xarm6_traj_controller/joint_trajectory", self._on_arm, reliable)
        self.node.create_subscription(Status, "/causeway/status", self.statuses.append, reliable)
        rng = np.random.default_rng(0)
        self.image = rng.integers(0, 255, (224, 224, 3), dtype=np.uint8)
        self._k = 0
        self.node.create_timer(0.02, self._tick)

    def _now(self):
        """The time everything is stamped with: the node's clock, or /clock's under sim_clock."""
        from rclpy.time import Time

        return Time(nanoseconds=int(round(self.sim_time * 1e9))) if self.sim_clock else self.node.get_clock().now()

    def _tick(self):
        from geometry_msgs.msg import Pose
        from sensor_msgs.msg import Image, JointState

        from causeway_msgs.msg import ObjectPoses

        if self.sim_clock:
            if not self.clock_running:
                return  # a frozen sim: no clock, no joints, no frames
            from rosgraph_msgs.msg import Clock

            self.sim_time += 0.02
            self.clock_pub.publish(Clock(clock=self._now().to_msg()))
        stamp = self._now().to_msg()
        if self.publish["joints"]:
            js = JointState(name=["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "drive_joint"])
            js.header.stamp = stamp
            if self.joint_stamp_offset_s:
                from rclpy.duration import Duration

                js.header.stamp = (self._now() + Duration(seconds=self.joint_stamp_offset_s)).to_msg()
            js.position = [float(x) for x in self.q] + [0.0]
            bad = self.corrupt["joints"]
            if bad == "nan":
                js.position[2] = float("nan")
            elif bad == "names":
                js.name = [n for n in js.name if n != "joint3"]
                js.position = js.position[:2] + js.position[3:]
            elif bad == "lengths":
                js.position = js.position[:5]
            self.joint_pub.publish(js)
        self._k += 1
        if self._k % 5:
            return
        for cam, pub in self.image_pubs.items():
            if self.publish[cam]:
                img = Image(height=224, width=224, encoding="rgb8", step=224 * 3)
                img.header.stamp = stamp
                if self.image_stamp_offset_s:
                    from rclpy.duration import Duration

                    img.header.stamp = (self._now() + Duration(seconds=self.image_stamp_offset_s)).to_msg()
                img.data = self.image.tobytes()
                if self.corrupt["images"] == "size":
                    img.data = self.image[:100].tobytes()
                elif self.corrupt["images"] == "encoding":
                    img.encoding = "mono16"
                pub.publish(img)
        if not self.publish["objects"]:  # e.g. the robot with nothing publishing the object poses
            return
        objs = ObjectPoses(stamp=stamp)
        for name, xyz in {"button": (0.26, -0.12, 0.04), "bowl": (0.40, 0.08, 0.02), "plate": (0.27, 0.30, 0.01),
                          "shelf": (0.55, 0.30, 0.12), "corn": (0.47, -0.10, 0.02), "drawer": (0.47, -0.36, 0.05)}.items():
            pose = Pose()
            pose.position.x, pose.position.y, pose.position.z = xyz
            pose.orientation.w = 1.0
            objs.names.append(name)
            objs.poses.append(pose)
            if self.objects_measured_offset_s is not None:
                from rclpy.duration import Duration

                objs.measured.append((self._now() + Duration(seconds=self.objects_measured_offset_s)).to_msg())
        self.objects_pub.publish(objs)

    def _on_arm(self, msg) -> None:
        self.arm_cmds.append((time.monotonic(), msg))
        self.arm_q.append(self.q.copy())  # the joints this robot was publishing when the command came

    def _split(self, since: float, hold: bool) -> list[tuple[float, object]]:
        """Commands received at or after ``since``: the holds (a one-point trajectory to the measured
        joints — what Jazzy's JTC accepts as "stop here") or the motions (everything else)."""
        out = []
        for (t, m), q in zip(self.arm_cmds, self.arm_q):
            is_hold = len(m.points) == 1 and np.allclose(m.points[0].positions, q, rtol=0, atol=1e-9)
            if t >= since and is_hold == hold:
                out.append((t, m))
        return out

    def holds(self, since: float = 0.0) -> list[tuple[float, object]]:
        return self._split(since, hold=True)

    def moves(self, since: float = 0.0) -> list[tuple[float, object]]:
        return self._split(since, hold=False)

    def fault_hold(self, since: float) -> float:
        """When the hold a fault caused arrived: the last hold received since ``since``. Not the
        first: under load a chunk can run out just before the fault (a ``bad_chunk`` hold) and the
        next chunk moves the arm again; the fault's hold is the one no motion follows."""
        holds = self.holds(since)
        assert holds, "no hold (one-point trajectory at the measured joints) after the fault"
        return holds[-1][0]

    def instruct(self, text: str) -> None:
        from std_msgs.msg import String

        self.instruction_pub.publish(String(data=text))

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def spin_until(self, predicate, timeout: float) -> bool:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            self.executor.spin_once(timeout_sec=0.01)
            if predicate():
                return True
        return False

    def last_status(self):
        return self.statuses[-1] if self.statuses else None

    def rejections(self) -> dict[str, int]:
        s = self.last_status()
        return dict(zip(s.rejection_causes, s.rejection_counts)) if s else {}

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)
