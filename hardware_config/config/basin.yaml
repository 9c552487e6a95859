# Entry basin S_B(g) (paper Sec. III-B): component-wise tolerance expansion of the demonstrated
# state set M_B. Tolerances are the paper's measured bands (Fig. 2).
tolerances:
  position_m: 0.030         # on p_EE - p_ref (30 mm)
  approach_axis_deg: 20.0   # angle between approach axes (±20°)
  roll_positive_rad: 0.5    # roll offset ρ of the hand vs the demonstrated state: -0.15 <= ρ <= +0.5
  roll_negative_rad: 0.15
gripper:                    # discrete gripper state from closure = drive_joint / 0.85
  open_max_closure: 0.25    # open when measured closure <= this
  command_closed_min: 0.5   # a command >= this is "close"
  full_closure_min: 0.9     # closed command, fingers stopped below this => something in the hand
  stall_tolerance: 0.02     # fingers "stopped": closure change per step <= this
  hold_radius_m: 0.10       # held object = nearest named object to the TCP within this
demonstrated_set:
  placement_steps: 15       # closed-phase M_B: first 15 steps (1.5 s) from grasp completion
