# `make demo` / `causeway demo`: one instruction switch in the headless sim, Causeway off then on.
# The scenario is one where the write re-enters with the committed flow head (b1c392c): plate ->
# button at step 30, initial state 1. In the evaluation harness it entered the button's handoff
# neighbourhood 4.5 s after the switch (8 of 9 probed cells re-entered, after 3.5-15 s); under
# ROS it re-entered at 6.5 s and handed off at 15.5 s (gripper gain 8: with 4 the RELEASE phase
# lasted 20+ s or alternated with PREPOINT in 4 runs of this and neighbouring cells). Bare never
# leaves the bowl. The heads rarely finish B after handoff
# (docs/results/README.md), so this is a showcase of one switch and its re-entry, not a rate.
policy: checkpoints/sim/flow       # policy bundle (relative to the repo root)
scene_task: plate                  # scene layout / initial state family
init_index: 1
seed: 0
first_instruction: put the bowl on the plate
switch_step: 30                    # policy steps (10 Hz) after the first instruction
second_instruction: press the button
timeout_s: 45.0                    # sim seconds after the switch
methods: [bare, causeway]
