policy: diffusion
write_site: model.decoder.blocks.0
adapter_options:
  layers:
  - 0
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 57
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.007828723173588514
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.7179746167652105
    median_write_response_m: 0.0029408219270408154
    median_delta_h_rel: 0.17882690220412037
  model.decoder.blocks.1:
    median_write_alignment: 0.6092546655083931
    median_write_response_m: 0.002078813035041094
    median_delta_h_rel: 0.170334319750692
  model.decoder.blocks.2:
    median_write_alignment: 0.6111176829618833
    median_write_response_m: 0.0012638585176318884
    median_delta_h_rel: 0.1756865575796844
  model.decoder.blocks.3:
    median_write_alignment: 0.6628477054414539
    median_write_response_m: 0.0009433171944692731
    median_delta_h_rel: 0.21425107148535938
