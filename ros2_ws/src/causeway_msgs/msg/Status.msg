# State of the Causeway policy node, published after every inference step and on every
# instruction (paper Sec. IV). World frame, SI units (m, rad, s).

builtin_interfaces/Time stamp

# The instruction last received and what it matched in the task library.
string instruction          # as received, truncated to 256 characters
string target_task          # task-library name, '' when the instruction is unknown
bool instruction_known

# What drives the arm now: 'idle' (no instruction), 'bare' (unmodified policy),
# 'causeway' (write engaged), 'hold' (safety hold: stale input, stop service, bad chunk).
string mode
# Schedule phase (Sec. IV-B): BARE, RELEASE, PREPOINT, APPROACH, DWELL, HANDOFF.
string phase
bool in_entry_basin         # xi^B(s) in S_B(g) at the switch / now
string[] basin_violations   # components of xi^B outside tolerance: position, approach, roll, gripper

# Return geometry (Eq. 5, 12-13) toward the current position target and R*.
float64[3] position_error   # e_p = p_target - p  [m]
float64[3] approach_error   # e_perp               [rad]
float64 roll_error          # r                    [rad]

# Write (Eq. 16): active channels, their gains, and ||delta_t||.
string[] channel_names
float64[] channel_gains
float64 write_norm

float64 decode_latency      # wall time of the last chunk decode [s]
float64 observation_to_command  # observation stamp of the chunk in use -> its first command sent [s]
uint32 chunk_index          # chunks decoded since the node started
uint32 skipped_actions      # actions of the chunk in use skipped at its swap-in (their time had passed)

# Safety envelope: rejections since start, one entry per cause.
string[] rejection_causes
uint32[] rejection_counts
uint32 rate_limited_commands  # commands sent slowed along their direction to the velocity/acceleration limits

string message              # human-readable note on the last event
