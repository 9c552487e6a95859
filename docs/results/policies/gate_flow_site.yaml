policy: flow
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 94
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008596251253038645
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8492623214810158
    median_write_response_m: 0.0206582797691226
    median_delta_h_rel: 0.12513822421827267
  model.decoder.blocks.1:
    median_write_alignment: 0.8159261055599187
    median_write_response_m: 0.01397568779066205
    median_delta_h_rel: 0.10238799816108014
  model.decoder.blocks.2:
    median_write_alignment: 0.85541166517374
    median_write_response_m: 0.01118238503113389
    median_delta_h_rel: 0.12411721162115494
  model.decoder.blocks.3:
    median_write_alignment: 0.9272180952991038
    median_write_response_m: 0.012053199578076601
    median_delta_h_rel: 0.11940190983151944
