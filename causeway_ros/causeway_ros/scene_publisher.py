"""``ros2 run causeway_ros scene_publisher``: the cell's calibrated object poses on ``/causeway/objects``.

On the robot nothing else knows where the objects are; the policy node holds (``missing_objects``)
until the task's objects have a pose. This node reads a scene file (``causeway_core.scene``:
object name → position + quaternion in ``link_base``, the task library's names; default
``hardware_config/config/scene.yaml``), checks it at start — an unknown object, a missing field, a
non-unit quaternion or a position outside the workspace stops the node with the file, object and
field named (exit 2) — and publishes it as ``causeway_msgs/ObjectPoses``, the message sim_node
publishes, every object in one message (the policy node keeps the newest message's set).

QoS reliable + transient-local, depth 1 (latched: a subscriber that starts later gets the poses at
once; the policy node's reliable/volatile subscription matches too). The message is republished
every ``1 / rate_hz`` s with a fresh stamp (node clock: sim time under ``use_sim_time``), so a
subscriber that judges freshness by arrival or stamp sees a live source. ObjectPoses has no header:
the frame is ``link_base`` by the message's definition, and the file's ``frame_id`` must say so.
The file is read once; restart the node after ``causeway scene teach``.
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import Pose
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from causeway_msgs.msg import ObjectPoses
from causeway_ros.node_main import spin_node

OBJECTS_TOPIC = "/causeway/objects"
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RATE_RANGE = (0.1, 100.0)


def objects_message(scene, stamp) -> ObjectPoses:
    msg = ObjectPoses()
    msg.stamp = stamp
    for name, obj in scene.objects.items():
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in obj.position)
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in obj.orientation)
        msg.names.append(name)
        msg.poses.append(pose)
    return msg


class ScenePublisher(Node):
    def __init__(self) -> None:
        super().__init__("scene_publisher")
        self.declare_parameter("scene_file", "", ParameterDescriptor(
            description="scene file ('' = hardware_config/config/scene.yaml)", read_only=True))
        lo, hi = RATE_RANGE
        self.declare_parameter("rate_hz", 2.0, ParameterDescriptor(
            description="republication rate of /causeway/objects (fresh stamp each time)", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi, step=0.0)],
            additional_constraints=f"{lo} <= rate_hz <= {hi}"))
        from causeway_core.paths import config_file
        from causeway_core.scene import load_scene

        path = str(self.get_parameter("scene_file").value) or str(config_file("scene.yaml"))
        self.scene = load_scene(path)  # SceneError (a ValueError) names what is wrong
        self.pub = self.create_publisher(ObjectPoses, OBJECTS_TOPIC, LATCHED_QOS)
        self.published = 0
        self.publish_now()
        self.create_timer(1.0 / float(self.get_parameter("rate_hz").value), self.publish_now)
        self.get_logger().info(f"scene_publisher: {len(self.scene.objects)} objects from {path} "
                               f"({', '.join(self.scene.objects)}) on {OBJECTS_TOPIC}, frame {self.scene.frame_id}")

    def publish_now(self) -> None:
        self.pub.publish(objects_message(self.scene, self.get_clock().now().to_msg()))
        self.published += 1


def main(argv: list[str] | None = None) -> int:
    return spin_node(ScenePublisher, "scene_publisher", argv)


if __name__ == "__main__":
    sys.exit(main())
