policy: diffusion
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 76
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008597607724368572
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8861090085748525
    median_write_response_m: 0.02102590538561344
    median_delta_h_rel: 0.14256963120940255
  model.decoder.blocks.1:
    median_write_alignment: 0.8506297131361497
    median_write_response_m: 0.017459611408412457
    median_delta_h_rel: 0.13950905647105483
  model.decoder.blocks.2:
    median_write_alignment: 0.9319757786847485
    median_write_response_m: 0.011664279270917177
    median_delta_h_rel: 0.17062918604514066
  model.decoder.blocks.3:
    median_write_alignment: 0.9584780291800554
    median_write_response_m: 0.01082372572273016
    median_delta_h_rel: 0.20239746906712486
