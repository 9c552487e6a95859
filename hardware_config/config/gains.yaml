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
# none reaches it). The three sim heads are calibrated on the committed checkpoints (trained
# 2026-12-17, then fine-tuned on the PRESS demos, diffusion also on one-way corn demos, then
# averaged with a GPU fine-tune and with a fine-tune on expert takeovers;
# docs/results/policies/calibration_<head>.json), at the rule's value but for flow's position and
# gripper and diffusion's position (below);
# `pi05` is a PLACEHOLDER and must be calibrated the same way on the user's checkpoint before use.
profiles:
  flow:        # calibration_flow.json (the PRESS fine-tune)
    position: 8.0   # median ΔJ^p 0.1005 m at 4, 0.20 at 8. The rule gives 4 by 0.5 mm, but at 4 none of 24
                    # probe switches into the button at step 30 re-entered (at 8: 12 handed off, 6 pressed;
                    # docs/results/sweep/causeway_probe_press*.jsonl); 8 as for the previous flow head
    approach: 32.0  # 0.12 rad at 32 (0.08 at 16): target not reached, the largest α
    roll_max: 8.0   # 0.80 rad at 8 (0.19 at 4)
    gripper: 8.0    # 17 at 8, 6.9 at 4 (2.5 at 2). The rule gives 4, but at 4 the ROS demo (plate → button)
                    # of an earlier flow head stayed in RELEASE for 11 s and did not re-enter; kept at 8
  parallel:    # calibration_parallel.json
    position: 16.0  # 0.15 m at 16 (0.08 at 8)
    approach: 32.0  # 0.04 rad at 32: target not reached
    roll_max: 16.0  # 0.58 rad at 16 (0.28 at 8)
    gripper: 8.0    # 6.1 at 8 (2.9 at 4)
  diffusion:   # calibration_diffusion.json: stage 6, stage 5 averaged with a fine-tune on expert takeovers (2026-12-20), DDIM η = 1
    position: 8.0   # 0.114 m at 4, 0.27 at 8: the rule gives 4 (target 0.1), as it did for stage 4; kept at 8, as then.
                    # At 8, 14 of 24 Causeway probe switches into the button at step 30 pressed it
                    # (docs/results/sweep/causeway_probe_diffusion_takeover_soup.jsonl; bare 0; stage 5 at 8: 17,
                    # causeway_probe_diffusion_soup.jsonl). (Stage 4: 0.1005 at 4; its probe pressed the button in 16
                    # at 4 and 15 at 8, with twice the RELEASE steps at 4:
                    # docs/results/sweep/causeway_probe_diffusion_cornyaw{,_p4}.jsonl.)
    approach: 32.0  # 0.30 rad at 32 (0.17 at 16)
    roll_max: 8.0   # 1.6 rad at 8 (0.16 at 4)
    gripper: 8.0    # 21 at 8 (3.5 at 4)
  pi05:        # real robot: LeRobot pi0.5, action expert layer 15 (paper Sec. V-A)
    position: 1.0
    approach: 0.5
    roll_max: 0.3
    gripper: 1.0
