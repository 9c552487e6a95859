policy: diffusion
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 68
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008493105415254831
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.8891610492718427
    median_write_response_m: 0.021027447655797005
    median_delta_h_rel: 0.13192902956288804
  model.decoder.blocks.1:
    median_write_alignment: 0.8496521454055741
    median_write_response_m: 0.01841394603252411
    median_delta_h_rel: 0.13789876629853934
  model.decoder.blocks.2:
    median_write_alignment: 0.9054509558528924
    median_write_response_m: 0.012384374625980854
    median_delta_h_rel: 0.1651261265395047
  model.decoder.blocks.3:
    median_write_alignment: 0.9465796006587899
    median_write_response_m: 0.011892443057149649
    median_delta_h_rel: 0.2008527160624147
