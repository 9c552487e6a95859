policy: diffusion
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 73
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008531472645699978
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8818288262874014
    median_write_response_m: 0.0209809597581625
    median_delta_h_rel: 0.12734006291624975
  model.decoder.blocks.1:
    median_write_alignment: 0.8456107185879775
    median_write_response_m: 0.017646264284849167
    median_delta_h_rel: 0.1379971042590085
  model.decoder.blocks.2:
    median_write_alignment: 0.9000191428522086
    median_write_response_m: 0.012184230610728264
    median_delta_h_rel: 0.16949520712090282
  model.decoder.blocks.3:
    median_write_alignment: 0.9401024181694654
    median_write_response_m: 0.012279767543077469
    median_delta_h_rel: 0.19729828710033487
