# `make demo` / `causeway demo`: one instruction switch in the headless sim, Causeway off then on.
# The scenario is one where the write re-enters and B is finished with the committed flow head
# (fine-tuned on the PRESS demos 2026-12-17) in the evaluation harness: corn -> button at step 30,
# initial state 6 handed off at step 144 and pressed the button, one of 6 successes in 24 Causeway
# probe switches into the button at step 30 (12 handed off; bare 0 of 24;
# docs/results/sweep/causeway_probe_press.jsonl). Under ROS on a 2-core VM it re-enters and hands
# off but has not pressed within the timeout (docs/results/README.md), so this is a showcase of one
# switch and its re-entry, not a rate.
policy: checkpoints/sim/flow       # policy bundle (relative to the repo root)
scene_task: corn                   # scene layout / initial state family
init_index: 6
seed: 0
first_instruction: put the corn in the drawer
switch_step: 30                    # policy steps (10 Hz) after the first instruction
second_instruction: press the button
timeout_s: 45.0                    # sim seconds after the switch
methods: [bare, causeway]
