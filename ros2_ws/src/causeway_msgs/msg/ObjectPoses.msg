# Named object poses in the world frame (robot base `link_base`), SI units.
# Published by sim_node (ground truth), or by perception / a static YAML on the robot.
# names[i] is the pose of poses[i]; names are the task library's object names
# (button, bowl, plate, shelf, corn, drawer).
builtin_interfaces/Time stamp
string[] names
geometry_msgs/Pose[] poses
