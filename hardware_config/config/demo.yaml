# `make demo` / `causeway demo`: one instruction switch in the headless sim, Causeway off then on.
# The scenario is the one where the write re-enters earliest with the committed flow head
# (fine-tuned on the PRESS demos 2026-12-17) in the evaluation harness: shelf -> button at step 30,
# initial state 7 handed off at step 109 of 24 Causeway probe switches into the button at step 30
# (12 handed off, 6 pressed; bare 0 of 24; docs/results/sweep/causeway_probe_press.jsonl); it
# did not press after the handoff (nor in 3 more draws, 2 of which handed off). Under ROS on this
# 2-core VM it re-entered in 8 of 8 runs (13.9-29 s after the switch). A showcase of one switch
# and its re-entry, not a rate (docs/results/README.md: rates, and ROS against the harness).
policy: checkpoints/sim/flow       # policy bundle (relative to the repo root)
scene_task: shelf                  # scene layout / initial state family
init_index: 7
seed: 0
first_instruction: put the bowl on the shelf
switch_step: 30                    # policy steps (10 Hz) after the first instruction
second_instruction: press the button
timeout_s: 45.0                    # sim seconds after the switch
methods: [bare, causeway]
real_time_factor: 1.0              # sim seconds per wall second (the policy decodes in wall time)
