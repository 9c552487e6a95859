# Engagement & handoff schedule (paper Sec. IV-B) and the T* rule (Sec. IV-A "Target").
# Steps are policy steps at 10 Hz. γ, N_γ, N_d are the paper's values (Sec. V-A), shared across
# all models; the remaining values are this project's choices (documented in
# causeway_core/config.py) and are fixed across tasks.
schedule:
  gamma_rad: 0.3            # γ: p0 -> p* switch once |r| < γ ...
  n_gamma: 20               # N_γ: ... or after this many further steps at the pre-point
  n_dwell: 15               # N_d: at most this many write steps inside the neighbourhood
  prepoint_distance_m: 0.05 # d0 of Eq. 17: p0 = p* - d0 ẑ*_w
  release_opening: 0.8      # ḡ: release ends when measured opening (1 - closure) exceeds this
  roll_kappa_rad: 0.3       # κ of the Eq. 15 roll taper (proportional band)
  roll_deadband_rad: 0.02   # ε of the Eq. 15 roll taper (dead band)
  prepoint_reached_m: 0.02  # "p0 reached": |p - p0| <= this
  prepoint_axis_deg: 10.0   # "approach axis aligned": angle(ẑ_w, ẑ*_w) <= this
  early_handoff_steps: 2    # closed around a non-empty grasp in the neighbourhood this many steps
  neighbourhood:            # handoff neighbourhood of T*
    position_m: 0.03
    approach_axis_deg: 20.0
  target_rule:              # the one fixed T* rule (causeway_core/targets.py)
    approach_offset_m: 0.12   # open phase: demonstrated state 120 mm before the contact pose
    placement_offset_m: 0.05  # closed phase: demonstrated state 50 mm after grasp completion
    min_demonstrations: 3     # fewer demonstrations of a task support no T* (a medoid of two is either one)
    min_support: 0.6          # share of per-demonstration candidates agreeing with T* on orientation + gripper (a clear majority)
