# Parameters of `ros2 run causeway_ros policy_node --ros-args --params-file <this file>`.
# Every parameter is declared (with its description) in causeway_ros/policy_node.py.
policy_node:
  ros__parameters:
    policy: ""                  # policy bundle folder: LeRobot checkpoint + reentry/ + causeway.yaml
    device: cuda                # robot PC: GPU (pi05); the sim demo passes cpu
    method: causeway            # causeway | bare
    gain_profile: ""            # '' = the bundle's causeway.yaml
    control_rate_hz: 10.0
    n_action_steps: 0           # actions per decoded chunk; 0 = the bundle's config.json n_action_steps
    # stale_joint_states_ms, stale_images_ms, stale_objects_ms: the watchdogs; default and upper bound
    #   are safety.yaml's stale_*_s (set a smaller value here to tighten one)
    cameras: [front, wrist]
    initial_instruction: ""
    status_rate_hz: 2.0
    noise_seed: 0               # decoding noise of chunk n after an instruction: chunk_seed(noise_seed, n)
    unknown_instruction: hold   # hold | bare: an instruction naming no task holds the arm (the sim passes bare)
    gripper_interface: trajectory                 # trajectory (sim, own xarm_driver) | action (xarm_ros2's GripperCommand)
    gripper_action: /xarm_gripper/gripper_action  # xarm_ros2's server (gripper_interface: action)
    gripper_max_effort: 10.0
    gripper_deadband_rad: 0.05                    # a new goal only when the drive_joint target moves this far
