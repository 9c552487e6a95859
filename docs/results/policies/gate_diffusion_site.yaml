policy: diffusion
write_site: model.decoder.blocks.3
adapter_options:
  layers:
  - 3
criterion: max median cos(write-induced motion, u^p) at gated states
n_gate_trials: 336
n_gated_states: 70
gated: "probe step >= 30 and |\u0394a| <= 0.1 x its step-0 value"
step0_median_delta_a_m: 0.008493105415254831
fallback: null
per_layer:
  model.decoder.blocks.0:
    median_write_alignment: 0.9060040351067772
    median_write_response_m: 0.020814226008951664
    median_delta_h_rel: 0.13482128362782672
  model.decoder.blocks.1:
    median_write_alignment: 0.8679049839044558
    median_write_response_m: 0.017418905161321163
    median_delta_h_rel: 0.13903122290965342
  model.decoder.blocks.2:
    median_write_alignment: 0.9260438722174491
    median_write_response_m: 0.012662499211728573
    median_delta_h_rel: 0.16822061264313753
  model.decoder.blocks.3:
    median_write_alignment: 0.94559557922208
    median_write_response_m: 0.012366361916065216
    median_delta_h_rel: 0.20331453268919425
