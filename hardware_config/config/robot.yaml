# UFACTORY xArm 6 + xArm Gripper as used by Causeway (real robot and MuJoCo twin).
# Radians, rad/s. Limits are UFACTORY's (hardware_config/urdf/xarm6_with_gripper.urdf).
description: urdf/xarm6_with_gripper.urdf   # relative to hardware_config/
base_frame: link_base
tcp_frame: tcp                               # 0.172 m along the flange z from link6
arm:
  joints:
    - {name: joint1, lower: -6.28318530718, upper: 6.28318530718, velocity: 3.14}
    - {name: joint2, lower: -2.059, upper: 2.0944, velocity: 3.14}
    - {name: joint3, lower: -3.927, upper: 0.19198, velocity: 3.14}
    - {name: joint4, lower: -6.28318530718, upper: 6.28318530718, velocity: 3.14}
    - {name: joint5, lower: -1.69297, upper: 3.14159265359, velocity: 3.14}
    - {name: joint6, lower: -6.28318530718, upper: 6.28318530718, velocity: 3.14}
  home: [0.0, -0.63153, -0.83315, 0.0, 1.46468, 0.0]   # TCP at (0.30, 0, 0.30) m pointing down (R = diag(1,-1,-1))
gripper:
  joint: drive_joint
  open: 0.0
  closed: 0.85        # drive_joint = 0.85 * g, g = closure command in [0, 1]
  velocity: 2.0
