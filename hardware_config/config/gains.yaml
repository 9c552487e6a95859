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
# +0.30 rad, roll +0.30 rad, gripper +4.0 on the chunk sums; the largest α on the ladder when
# none reaches it). The three sim heads are calibrated on the committed checkpoints
# (docs/results/policies/calibration_<head>.json); `pi05` is a PLACEHOLDER and must be calibrated
# the same way on the user's checkpoint before use.
profiles:
  flow:        # calibration_flow.json (checkpoints of b1c392c)
    position: 8.0   # median ΔJ^p 0.13 m at 8 (0.05 at 4)
    approach: 16.0  # 0.05 rad at 16, 0.08 at 32: target not reached; the rule would take 32, but
                    # 4 switch trials re-entered 3/4 at 16 vs 2/4 at 32 (later), so the knee stays
    roll_max: 8.0   # median ΔJ^r 0.56 rad at 8 (0.16 at 4)
    gripper: 8.0    # median ΔJ^g 5.7 at 4, 13.5 at 8. The rule gives 4, but at 4 RELEASE lasted
                    # 20+ s or kept re-entering in 4 ROS demo runs; at 8 each release took <= 1 s
  parallel:    # calibration_parallel.json
    position: 16.0  # 0.15 m at 16 (0.08 at 8)
    approach: 32.0  # 0.04 rad at 32: target not reached
    roll_max: 8.0   # 0.30 rad at 8 (0.15 at 4)
    gripper: 8.0    # 6.6 at 8 (3.1 at 4)
  diffusion:   # calibration_diffusion.json
    position: 8.0   # 0.19 m at 8 (0.05 at 4)
    approach: 32.0  # 0.28 rad at 32 (0.12 at 16): target not reached
    roll_max: 4.0   # 0.36 rad at 4 (0.08 at 2)
    gripper: 4.0    # 4.9 at 4 (1.7 at 2)
  pi05:        # real robot: LeRobot pi0.5, action expert layer 15 (paper Sec. V-A)
    position: 1.0
    approach: 0.5
    roll_max: 0.3
    gripper: 1.0
