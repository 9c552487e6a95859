policy: flow
write_site: model.decoder.blocks.0
adapter_options:
  layers:
  - 0
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 82
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008056949824094772
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8241524462500636
    median_write_response_m: 0.02405546884983778
    median_delta_h_rel: 0.19009953131974222
  model.decoder.blocks.1:
    median_write_alignment: 0.7809136356997822
    median_write_response_m: 0.019493171013891697
    median_delta_h_rel: 0.1809047446705725
  model.decoder.blocks.2:
    median_write_alignment: 0.7977584474046227
    median_write_response_m: 0.014000569004565477
    median_delta_h_rel: 0.17254654240781858
  model.decoder.blocks.3:
    median_write_alignment: 0.811138299747894
    median_write_response_m: 0.013513995800167322
    median_delta_h_rel: 0.17708488570292624
