# Evaluation protocol defaults (paper Sec. V-A "Protocol and metric", Table I) for the sim twin.
# Steps are policy steps at 10 Hz. Read by causeway_core/eval/config.py (unknown keys rejected).
protocol:
  timings: ["30", "60", "done"]   # switch at step 30, step 60, or after A completes
  n_initial_states: 8             # initial states k = 0..7 (sim_bridge/config/layout.yaml)
  rollouts: 3                     # R rollouts per (pair, timing, initial state): the sim seed
  source_horizon: 200             # "done": A gets at most this many steps to complete before the switch
  target_horizon: 250             # steps after the switch for B to succeed; also B's from-scratch horizon (rho_B)
  n_action_steps: null            # actions executed per decoded chunk; null = the bundle's (config.json)
methods: [bare, cpg, caa, action, causeway, placement, servo_single, servo_wrist_first]
baselines:
  cpg_weight: 2.0                 # w of v_A + w (v_B - v_A)
  caa_gain: 1.0                   # alpha of CAA's unit direction, hidden-state units (like gains.yaml)
  action_residual:                # per-action residual magnitudes of the action-space baseline
    position: 0.005               # m / step
    approach: 0.02                # rad / step
    roll: 0.02                    # rad / step
    gripper: 0.1                  # closure / step
references:                       # privileged sim references (external state manipulation)
  servo_speed_m: 0.011            # m / step (the scripted expert's transit speed)
  servo_rate_rad: 0.10            # rad / step
  servo_max_steps: 120            # servo steps (counted in the target horizon) before handing over
  servo_reached_m: 0.005
  servo_reached_rad: 0.05
  wrist_first_lift_m: 0.05        # wrist-first: lift this much, rotate to R*, then go to p0, then p*
render:
  size: null                      # null: cameras.yaml sizes; an int renders both cameras square (CI, dev)
  image_age_steps: 0              # images this many 10 Hz steps older than the joint state (ROS sim: 0-1)
diagnostics:
  escape_steps: [0, 15, 30, 45, 60]  # states along A at which the escape map probes
  escape_horizon: 60              # short-horizon rollout per probe
  escape_reach_m: 0.05            # "reached the object of l": TCP within this of o_l
  escape_threshold: 0.5           # |F(s)| counts instructions with escape rate >= this
  gate_steps: [0, 10, 20, 30, 40, 50, 60]
  tolerance:                      # entry-basin tolerance sweep around the open-phase T* (Fig. 2)
    position_m: [-0.04, -0.02, -0.01, 0.0, 0.01, 0.02, 0.04]   # fine enough to resolve a band under the paper's 30 mm
    approach_deg: [-20, -10, -5, -2, -1, 0, 1, 2, 5, 10, 20]
    roll_rad: [-0.3, -0.15, -0.05, 0.0, 0.05, 0.15, 0.3, 0.5]
    horizon: 200
