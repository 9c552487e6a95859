policy: parallel
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 92
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008172327652573586
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.6478467338190155
    median_write_response_m: 0.001257779193110764
    median_delta_h_rel: 0.21871520899567148
  model.decoder.blocks.1:
    median_write_alignment: 0.8143400907216334
    median_write_response_m: 0.0009027864143718034
    median_delta_h_rel: 0.13072999148291176
  model.decoder.blocks.2:
    median_write_alignment: 0.8383890901080506
    median_write_response_m: 0.0009586745873093605
    median_delta_h_rel: 0.10892678343797718
  model.decoder.blocks.3:
    median_write_alignment: 0.8471728874739323
    median_write_response_m: 0.0010868533863686025
    median_delta_h_rel: 0.08814039865951603
