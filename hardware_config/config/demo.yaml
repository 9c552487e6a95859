# `make demo` / `causeway demo`: one instruction switch in the headless sim, Causeway off then on.
# The scenario is a cell of the flow head's sweep (docs/results/sweep/h100.md) where the write
# works about half the time: shelf -> button at step 60 succeeded in 0/8 initial states bare and
# 4/8 with Causeway (this one, #4, among them). It is a showcase of one switch, not a rate.
policy: checkpoints/sim/flow       # policy bundle (relative to the repo root)
scene_task: shelf                  # scene layout / initial state family
init_index: 4
seed: 0
first_instruction: put the bowl on the shelf
switch_step: 60                    # policy steps (10 Hz) after the first instruction
second_instruction: press the button
timeout_s: 45.0                    # sim seconds after the switch
methods: [bare, causeway]
