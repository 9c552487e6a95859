policy: parallel
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 85
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008802883327007294
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.593393153698399
    median_write_response_m: 0.012856196612119675
    median_delta_h_rel: 0.13636808944686646
  model.decoder.blocks.1:
    median_write_alignment: 0.7830425229906766
    median_write_response_m: 0.009754832834005356
    median_delta_h_rel: 0.08466859096397614
  model.decoder.blocks.2:
    median_write_alignment: 0.840574808979784
    median_write_response_m: 0.009615404531359673
    median_delta_h_rel: 0.0583850988935909
  model.decoder.blocks.3:
    median_write_alignment: 0.8510461141750699
    median_write_response_m: 0.01039974670857191
    median_delta_h_rel: 0.04479118281163991
