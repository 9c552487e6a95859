# `make demo` / `causeway demo`: one instruction switch in the headless sim, Causeway off then on.
policy: checkpoints/sim/flow       # policy bundle (relative to the repo root)
scene_task: corn                   # scene layout / initial state family
init_index: 2
seed: 0
first_instruction: put the corn in the drawer
switch_step: 60                    # policy steps (10 Hz) after the first instruction
second_instruction: press the button
timeout_s: 45.0                    # sim seconds after the switch
methods: [bare, causeway]
