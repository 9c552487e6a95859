policy: diffusion
write_site: model.decoder.blocks.0
adapter_options:
  layers:
  - 0
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 75
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008387633599340916
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8115783397913047
    median_write_response_m: 0.012815100140869617
    median_delta_h_rel: 0.1495625841952341
  model.decoder.blocks.1:
    median_write_alignment: 0.767345715455297
    median_write_response_m: 0.011277690529823303
    median_delta_h_rel: 0.1491698635847503
  model.decoder.blocks.2:
    median_write_alignment: 0.7689646548571013
    median_write_response_m: 0.008140575140714645
    median_delta_h_rel: 0.1773431919734061
  model.decoder.blocks.3:
    median_write_alignment: 0.802845607651139
    median_write_response_m: 0.0071817138232290745
    median_delta_h_rel: 0.2096995490815309
