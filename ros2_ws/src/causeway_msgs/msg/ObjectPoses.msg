# Named object poses in the world frame (robot base `link_base`), SI units.
# Published by sim_node (ground truth), or on the robot by scene_publisher (a calibrated scene
# file) or tag_localizer (AprilTags).
# names[i] is the pose of poses[i]; names are the task library's object names
# (button, bowl, plate, shelf, corn, drawer).
builtin_interfaces/Time stamp
string[] names
geometry_msgs/Pose[] poses
# When poses[i] was last measured (tag_localizer: an object not seen keeps its last pose while
# this ages). Empty: the poses do not age (the sim's ground truth, a calibrated scene file).
builtin_interfaces/Time[] measured
