<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hardware_config</name>
  <version>0.1.0</version>
  <description>Causeway data package: xArm 6 description, robot/camera/topic/safety YAML, gain profiles, task library.</description>
  <maintainer email="causeway@example.com">Causeway</maintainer>
  <license>Apache-2.0 (config); BSD-3-Clause (xArm description, from UFACTORY xarm_ros)</license>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
