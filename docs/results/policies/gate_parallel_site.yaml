policy: parallel
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 95
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008291940670460463
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.5890438546974905
    median_write_response_m: 0.012873481027781963
    median_delta_h_rel: 0.16741688217396222
  model.decoder.blocks.1:
    median_write_alignment: 0.7317334113755628
    median_write_response_m: 0.01051769033074379
    median_delta_h_rel: 0.1109844635879325
  model.decoder.blocks.2:
    median_write_alignment: 0.8340294649134196
    median_write_response_m: 0.010353995487093925
    median_delta_h_rel: 0.0853742101989626
  model.decoder.blocks.3:
    median_write_alignment: 0.859734695989513
    median_write_response_m: 0.01118203904479742
    median_delta_h_rel: 0.06544391792965279
