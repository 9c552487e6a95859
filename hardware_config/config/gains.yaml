# Causeway write gains per architecture (paper Eq. 15-16, Sec. V-A): one fixed profile per
# architecture, shared across task pairs and switch timings.
#   position  α_p        gain of the position channel ĝ^p
#   approach  α_⊥        gain of the approach-axis channel ĝ^⊥
#   roll_max  α_r^max    ceiling of the Eq. 15 roll taper (κ, ε are in schedule.yaml)
#   gripper   α_g        gain of the gripper (release) channel ĝ^g
# Gains are norms of the shared write vector δ in the action stream's hidden space, so they scale
# with each model's hidden-state magnitude.
# Calibration (bench/calibrate_gains.py): at the scripted expert's step-30/60 states of every task
# A, toward every other task B's first schedule target, decode with δ = α ĝ^c on a ladder of α and
# take the smallest α whose median change of J^c reaches the target (position +0.10 m, approach
# +0.30 rad, roll +0.30 rad, gripper +4.0 on the chunk sums). Only `flow` is calibrated so far;
# the other profiles are PLACEHOLDERS and must be calibrated the same way before use.
profiles:
  flow:        # calibrated on checkpoints/sim/flow: docs/results/policies/calibration_flow.json
    position: 8.0   # median ΔJ^p 0.18 m at 8 (0.08 at 4)
    approach: 16.0  # saturates: 0.05 rad at 16, 0.07 at 32 (target 0.3 not reached); the knee
    roll_max: 8.0   # median ΔJ^r 0.78 rad at 8 (0.27 at 4)
    gripper: 4.0    # median ΔJ^g 8.0 at 4 (3.8 at 2)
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
