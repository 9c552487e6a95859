# `make demo` / `causeway demo`: one instruction switch in the headless sim, run bare and then with
# Causeway. The scenario is chosen by a rule: the first switch at step 30, in the harness sweep's
# order (initial state, then the library's cross-object pairs), on which the headline Causeway trial
# of the committed flow head completes B (docs/results/reentry/flow_v2.jsonl: shelf -> button,
# initial state 0, pressed after a handoff at step 122; bare fails every cross-object switch). The
# ROS stack decodes in wall time, so its run can differ from the harness's. A showcase of one
# switch, not a rate (rates: docs/results/README.md).
policy: checkpoints/sim/flow       # policy bundle (relative to the repo root)
scene_task: shelf                  # scene layout / initial state family
init_index: 0
seed: 0
first_instruction: put the bowl on the shelf
switch_step: 30                    # policy steps (10 Hz) after the first instruction
second_instruction: press the button
timeout_s: 45.0                    # sim seconds after the switch
methods: [bare, causeway]
real_time_factor: 1.0              # sim seconds per wall second (the policy decodes in wall time)
