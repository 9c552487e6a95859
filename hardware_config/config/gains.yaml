# Causeway write gains per architecture (paper Eq. 15-16, Sec. V-A): one fixed profile per
# architecture, shared across task pairs and switch timings.
#   position  α_p        gain of the position channel ĝ^p
#   approach  α_⊥        gain of the approach-axis channel ĝ^⊥
#   roll_max  α_r^max    ceiling of the Eq. 15 roll taper (κ, ε are in schedule.yaml)
#   gripper   α_g        gain of the gripper (release) channel ĝ^g
# Gains are norms of the shared write vector δ in the action stream's hidden space, so they scale
# with each model's hidden-state magnitude.
# PLACEHOLDERS: these values are NOT calibrated. They must be calibrated per architecture on the
# trained policies (e.g. as a fraction of the median action-token hidden-state norm at the write
# site) before any result is reported; record the calibration run next to any change.
profiles:
  flow:        # project sim policy, flow-matching action head
    position: 1.0
    approach: 0.5
    roll_max: 0.3
    gripper: 1.0
  parallel:    # project sim policy, parallel-decoding (single forward pass) head
    position: 1.0
    approach: 0.5
    roll_max: 0.3
    gripper: 1.0
  diffusion:   # project sim policy, diffusion head
    position: 1.0
    approach: 0.5
    roll_max: 0.3
    gripper: 1.0
  pi05:        # real robot: LeRobot pi0.5, action expert layer 15 (paper Sec. V-A)
    position: 1.0
    approach: 0.5
    roll_max: 0.3
    gripper: 1.0
