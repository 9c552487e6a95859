policy: diffusion
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 87
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.0085713230073452
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8713679321514984
    median_write_response_m: 0.021641168743371964
    median_delta_h_rel: 0.12713537319083523
  model.decoder.blocks.1:
    median_write_alignment: 0.8089978173236348
    median_write_response_m: 0.01770409755408764
    median_delta_h_rel: 0.13449568361859834
  model.decoder.blocks.2:
    median_write_alignment: 0.8659588138489982
    median_write_response_m: 0.012145302258431911
    median_delta_h_rel: 0.1607752014944232
  model.decoder.blocks.3:
    median_write_alignment: 0.8882368765627786
    median_write_response_m: 0.012013573199510574
    median_delta_h_rel: 0.18969651031477253
