<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>control_msgs</name>
  <version>5.0.0</version>
  <description>Stand-in for CI and this build environment: the GripperCommand action of
    ros-controls/control_msgs (Jazzy), field for field, so the policy node's GripperCommand client
    (xarm_ros2's xarm_gripper/gripper_action) is tested over real DDS where no control_msgs wheel
    exists. scripts/build_ws.sh skips it wherever a control_msgs is installed (the robot PC's apt
    Jazzy): it must never shadow the real package.</description>
  <maintainer email="causeway@example.com">Causeway</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>action_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
