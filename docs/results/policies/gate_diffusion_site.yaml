policy: diffusion
write_site: model.decoder.blocks.0
adapter_options:
  layers:
  - 0
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 91
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008489859756082296
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.7899633505476256
    median_write_response_m: 0.02499045804142952
    median_delta_h_rel: 0.18771163265325333
  model.decoder.blocks.1:
    median_write_alignment: 0.73009533903852
    median_write_response_m: 0.023304184898734093
    median_delta_h_rel: 0.15858352101340115
  model.decoder.blocks.2:
    median_write_alignment: 0.696930492539946
    median_write_response_m: 0.014955098740756512
    median_delta_h_rel: 0.16594706933020492
  model.decoder.blocks.3:
    median_write_alignment: 0.7104259096866004
    median_write_response_m: 0.011078613810241222
    median_delta_h_rel: 0.19215241801684627
