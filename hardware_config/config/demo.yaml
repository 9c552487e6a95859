# `make demo` / `causeway demo`: one instruction switch in the headless sim, Causeway off then on.
policy: checkpoints/sim/flow       # policy bundle (relative to the repo root)
scene_task: plate                  # scene layout / initial state family
init_index: 0
seed: 0
first_instruction: put the bowl on the plate
switch_step: 60                    # policy steps (10 Hz) after the first instruction
second_instruction: press the button
timeout_s: 45.0                    # sim seconds after the switch
methods: [bare, causeway]
