# Safety envelope applied to EVERY command the policy node (or xarm_driver) sends, whatever
# produced it (DESIGN.md §5). SI units: m, rad, s. World frame = link_base.
joint_limit_margin_rad: 0.02       # keep this far inside the URDF's joint limits
max_joint_velocity_rad_s: 1.0      # per joint; well below the xArm 6's 3.14 rad/s
max_joint_acceleration_rad_s2: 10.0  # per joint: commands (envelope, vs the last accepted one) and the
                                   #   driver's servo targets; half the xArm 6's ~20 rad/s^2
max_joint_jerk_rad_s3: 100.0       # per joint: the driver's servo targets (ruckig)
max_joint_step_rad: 0.15           # largest change of any joint target in one command
max_tcp_step_m: 0.04               # largest TCP translation between current pose and command
workspace:                         # TCP must stay inside this box (table at z = 0)
  x: [0.10, 0.75]
  y: [-0.50, 0.50]
  z: [0.002, 0.65]                 # floor 2 mm above the table: the demonstrated grasps reach 4.6 mm (the
                                   #   cob) and 12 mm (the bowl) above it (the TCP is the fingertips' centre)
stale_joint_states_s: 0.25         # hold position when /joint_states is older than this
stale_images_s: 0.5                # hold position when any camera is older than this
stale_objects_s: 2.0               # hold while the write steers by an object pose measured longer ago
