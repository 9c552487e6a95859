# Parameters of `ros2 run causeway_ros xarm_driver --ros-args --params-file <this file>` (the xArm 6 over
# xarm-python-sdk, for robots without xarm_ros2). Every parameter is declared, with its description,
# in causeway_ros/xarm_driver.py; the node also reads this file for its defaults.
# Joint limits and the velocity, acceleration and jerk limits of the servo targets come from robot.yaml
# and safety.yaml (one source of truth); the targets are made by ruckig under them.
xarm_driver:
  ros__parameters:
    robot_ip: "192.168.1.185"          # the xArm control box (set yours)
    api_factory: "xarm.wrapper:XArmAPI"  # the real SDK; tests pass causeway_ros.xarm_api_double:RecordingXArmAPI
    servo_rate_hz: 100.0               # set_servo_angle_j rate while a trajectory runs
    joint_state_rate_hz: 50.0          # /joint_states rate (get_servo_angle)
    gripper_rate_hz: 10.0              # gripper read + changed-target rate (Modbus round trips are slow)
    stale_command_ms: 500.0            # hold when no trajectory came for this long while moving (policy sends at 10 Hz)
    enable_gripper: true
    gripper_speed_rpm: 2000.0          # xarm_ros2's default xarm_gripper.speed
    gripper_deadband_pulse: 5.0        # of 850 pulses full stroke
    startup_timeout_s: 3.0
    max_tracking_error_rad: 0.1        # servo target vs measured joints beyond this on any joint: fault
                                       #   (at 1 rad/s a 30 ms lag + 8 ms latency is 0.04 rad)
