# `make demo` / `causeway demo`: one instruction switch in the headless sim, run bare and then with
# Causeway. The scenario is chosen by a rule: the first switch in the harness sweep's order (initial
# state, then timing 30 / 60 / done, then the cross-object pairs) on which the headline Causeway
# trial of the committed flow head completes B (docs/results/reentry/flow_v3.jsonl; no step-30 switch
# completes there) and on which the write engages on the ROS stack. The first, corn -> button at
# step 60 from state 1, stays BARE on the ROS stack (the e2e test's run, decoding in wall time; not
# investigated); the second is this one: shelf -> button at step 60, initial state 5, pressed after a
# handoff at step 110 in the harness. Bare fails every cross-object switch. The ROS stack's run can
# differ from the harness's. A showcase of one switch, not a rate (rates: docs/results/README.md).
policy: checkpoints/sim/flow       # policy bundle (relative to the repo root)
scene_task: shelf                  # scene layout / initial state family
init_index: 5
seed: 0
first_instruction: put the bowl on the shelf
switch_step: 60                    # policy steps (10 Hz) after the first instruction
second_instruction: press the button
timeout_s: 45.0                    # sim seconds after the switch
methods: [bare, causeway]
real_time_factor: 1.0              # sim seconds per wall second (the policy decodes in wall time)
