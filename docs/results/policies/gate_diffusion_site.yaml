policy: diffusion
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 82
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.00861547002568841
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8913730246988292
    median_write_response_m: 0.020831787027418613
    median_delta_h_rel: 0.12617285901981778
  model.decoder.blocks.1:
    median_write_alignment: 0.8575348170206487
    median_write_response_m: 0.01753140240907669
    median_delta_h_rel: 0.1354792590809229
  model.decoder.blocks.2:
    median_write_alignment: 0.8967073957155326
    median_write_response_m: 0.012298158835619688
    median_delta_h_rel: 0.16292946840582956
  model.decoder.blocks.3:
    median_write_alignment: 0.9372312462673076
    median_write_response_m: 0.011182973627001047
    median_delta_h_rel: 0.1910488525840307
