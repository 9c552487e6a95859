policy: flow
write_site: model.decoder.blocks.0
adapter_options:
  layers:
  - 0
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 118
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.00835375627502799
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8667482570132121
    median_write_response_m: 0.02218450792133808
    median_delta_h_rel: 0.15384740155933807
  model.decoder.blocks.1:
    median_write_alignment: 0.8163450389956536
    median_write_response_m: 0.014751415234059095
    median_delta_h_rel: 0.1422816967026154
  model.decoder.blocks.2:
    median_write_alignment: 0.8078932719158918
    median_write_response_m: 0.009583410806953907
    median_delta_h_rel: 0.1404190165794989
  model.decoder.blocks.3:
    median_write_alignment: 0.8438983394145737
    median_write_response_m: 0.009329210966825485
    median_delta_h_rel: 0.1406051089185047
