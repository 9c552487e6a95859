# `make demo` / `causeway demo`: one instruction switch in the headless sim, run bare and then with
# Causeway. The scenario is the committed flow head on the shelf scene, initial state 7, switched to
# the button at step 30: a switch on which the write re-enters the button's handoff neighbourhood
# (the end-to-end test requires it). A showcase of one switch, not a rate (rates:
# docs/results/README.md).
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
