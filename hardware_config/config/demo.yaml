# `make demo` / `causeway demo`: one instruction switch in the headless sim, Causeway off then on.
# The scenario is one where the write re-enters and B is finished with the committed flow head
# (trained 2026-12-17): shelf -> button at step 30, initial state 7. In the evaluation harness it
# handed off at step 148 and pressed the button; it is the one success of 24 Causeway probe
# switches into the button at step 30 (23 re-entered, 18 handed off;
# docs/results/sweep/causeway_probe_mix360.jsonl). Bare never leaves the bowl. The heads rarely
# finish B after handoff (docs/results/README.md), so this is a showcase of one switch and its
# re-entry, not a rate.
policy: checkpoints/sim/flow       # policy bundle (relative to the repo root)
scene_task: shelf                  # scene layout / initial state family
init_index: 7
seed: 0
first_instruction: put the bowl on the shelf
switch_step: 30                    # policy steps (10 Hz) after the first instruction
second_instruction: press the button
timeout_s: 45.0                    # sim seconds after the switch
methods: [bare, causeway]
