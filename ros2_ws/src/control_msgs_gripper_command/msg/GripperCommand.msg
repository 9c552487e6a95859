# control_msgs/msg/GripperCommand (as in ros-controls/control_msgs)
float64 position
float64 max_effort
