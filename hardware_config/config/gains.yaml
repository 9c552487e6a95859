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
# none reaches it). The sim profiles belong to the committed checkpoints in checkpoints/sim/<head>;
# each head's ladder is in docs/results/policies/calibration_<head>.json. The comment on a value
# gives that median change ΔJ at the value; where the value is not the rule's,
# docs/results/README.md ("Gains") gives the measurement it rests on.
# `pi05` is a PLACEHOLDER and must be calibrated the same way on the user's checkpoint before use.
profiles:
  flow:        # calibration_flow.json
    position: 8.0   # α_p: ΔJ^p 0.20 m at 8 (0.1005 m at 4, the rule's α)
    approach: 32.0  # α_⊥: ΔJ^⊥ 0.12 rad at 32, below the target: the ladder's largest α
    roll_max: 8.0   # α_r^max: ΔJ^r 0.80 rad at 8 (0.19 at 4)
    gripper: 8.0    # α_g: ΔJ^g 17 at 8 (6.9 at 4, the rule's α)
  flow_tilt:   # calibration_flow_tilt.json (checkpoints/sim/flow_tilt; the rule's α for every channel)
    position: 4.0   # α_p: ΔJ^p 0.111 m at 4 (0.057 at 2)
    approach: 4.0   # α_⊥: ΔJ^⊥ 0.43 rad at 4 (0.21 at 2; 1.48 at flow's 32)
    roll_max: 4.0   # α_r^max: ΔJ^r 0.34 rad at 4 (0.10 at 2)
    gripper: 4.0    # α_g: ΔJ^g 6.4 at 4 (2.4 at 2)
  parallel:    # calibration_parallel.json
    position: 16.0  # α_p: ΔJ^p 0.15 m at 16 (0.08 at 8)
    approach: 32.0  # α_⊥: ΔJ^⊥ 0.0455 rad at 32, below the target: the ladder's largest α
    roll_max: 16.0  # α_r^max: ΔJ^r 0.568 rad at 16 (0.274 at 8)
    gripper: 8.0    # α_g: ΔJ^g 5.63 at 8 (2.69 at 4)
  diffusion:   # calibration_diffusion.json (decoded with DDIM η = 1)
    position: 8.0   # α_p: ΔJ^p 0.27 m at 8 (0.114 m at 4, the rule's α)
    approach: 32.0  # α_⊥: ΔJ^⊥ 0.30 rad at 32 (0.17 at 16)
    roll_max: 8.0   # α_r^max: ΔJ^r 1.6 rad at 8 (0.16 at 4)
    gripper: 8.0    # α_g: ΔJ^g 21 at 8 (3.5 at 4)
  pi05:        # real robot: LeRobot pi0.5, action expert layer 15 (paper Sec. V-A)
    position: 1.0
    approach: 0.5
    roll_max: 0.3
    gripper: 1.0
  # Options beyond the paper's rule (config.GainProfile): each is evaluated as its own row, never
  # as the headline Causeway. hold_open: the gripper channel joins the return (through the dwell)
  # to a T* whose demonstrated hand is open; position_taper_m: α_p · min(1, |e_p| / κ_p);
  # handoff_inside: hand over only from inside T*'s neighbourhood, in T*'s gripper state.
  flow_hold_open:
    extends: flow
    hold_open: true
  parallel_hold_open:
    extends: parallel
    hold_open: true
  diffusion_hold_open:
    extends: diffusion
    hold_open: true
  flow_handoff_inside:
    extends: flow
    handoff_inside: true
  flow_inside_hold_open:
    extends: flow
    handoff_inside: true
    hold_open: true
  flow_tilt_inside_hold_open:
    extends: flow_tilt
    handoff_inside: true
    hold_open: true
  parallel_handoff_inside:
    extends: parallel
    handoff_inside: true
  parallel_inside_hold_open:
    extends: parallel
    handoff_inside: true
    hold_open: true
  diffusion_handoff_inside:
    extends: diffusion
    handoff_inside: true
  diffusion_inside_hold_open:
    extends: diffusion
    handoff_inside: true
    hold_open: true
