policy: parallel
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 99
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.009024787228554487
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.5689022595353577
    median_write_response_m: 0.012282784096896648
    median_delta_h_rel: 0.14755208628898278
  model.decoder.blocks.1:
    median_write_alignment: 0.7700597637823424
    median_write_response_m: 0.009130037389695644
    median_delta_h_rel: 0.08617421292339905
  model.decoder.blocks.2:
    median_write_alignment: 0.844125670026925
    median_write_response_m: 0.009555374272167683
    median_delta_h_rel: 0.05373980512653318
  model.decoder.blocks.3:
    median_write_alignment: 0.8516573481984835
    median_write_response_m: 0.010470591485500336
    median_delta_h_rel: 0.03913092845514057
