policy: flow
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 85
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.0085931196808815
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8219848590289193
    median_write_response_m: 0.020211298018693924
    median_delta_h_rel: 0.1363351640548064
  model.decoder.blocks.1:
    median_write_alignment: 0.7785256207840294
    median_write_response_m: 0.014395438134670258
    median_delta_h_rel: 0.1153743668046446
  model.decoder.blocks.2:
    median_write_alignment: 0.7964983376583703
    median_write_response_m: 0.011637227609753609
    median_delta_h_rel: 0.12985493856799252
  model.decoder.blocks.3:
    median_write_alignment: 0.898989684391118
    median_write_response_m: 0.01317860558629036
    median_delta_h_rel: 0.12405387459307292
