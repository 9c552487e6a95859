button:
  targets:
    open:
      distance_m: 0.12
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - 0.006253447144650339
      - 0.022494221646543598
      - 0.11054196486650994
      phase: open
      position_spread_m: 0.0032790662450934227
      reference: button
      rotation_spread_rad: 0.00021953222846698918
      rotation_xyzw:
      - 0.99997843207384
      - -0.00655488987994744
      - -0.00037833675609943827
      - 0.00016020956672651502
      rule: contact-distance-karcher-v1
      task: button
  task: button
corn:
  targets:
    closed:
      distance_m: 0.05
      n_demonstrations: 45
      n_short: 0
      offset_m:
      - 0.010717507572873836
      - 0.2706690476721513
      - 0.03543932504089096
      phase: closed
      position_spread_m: 0.020889579144370146
      reference: drawer
      rotation_spread_rad: 0.21576947471135588
      rotation_xyzw:
      - 0.7317520753271411
      - 0.6815699819602817
      - 0.0006152559150959235
      - 0.0009388318499059746
      rule: contact-distance-karcher-v1
      task: corn
    open:
      distance_m: 0.12
      n_demonstrations: 45
      n_short: 0
      offset_m:
      - -0.025528435172179526
      - 0.013041291219975644
      - 0.10039163809621426
      phase: open
      position_spread_m: 0.005639039063291409
      reference: corn
      rotation_spread_rad: 0.21559507432913902
      rotation_xyzw:
      - -0.731841632019477
      - -0.6814746940246702
      - 0.0002127796305444556
      - 0.0001475529719614442
      rule: contact-distance-karcher-v1
      task: corn
  task: corn
plate:
  targets:
    closed:
      distance_m: 0.05
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - 0.13974094938860368
      - -0.2231103305283126
      - 0.052932418917904185
      phase: closed
      position_spread_m: 0.03337763549177864
      reference: plate
      rotation_spread_rad: 0.0009233315602628405
      rotation_xyzw:
      - -0.9999460644818585
      - -0.010384028908524781
      - -0.00019949566096240723
      - 1.6503063538376073e-05
      rule: contact-distance-karcher-v1
      task: plate
    open:
      distance_m: 0.12
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.018274723188307453
      - -0.012044337686702452
      - 0.11079677765488377
      phase: open
      position_spread_m: 0.004211000148817012
      reference: bowl
      rotation_spread_rad: 0.0006885167918286221
      rotation_xyzw:
      - -0.9999624550084694
      - -0.008657476151125295
      - 0.00036761716139513807
      - 3.921415827790339e-05
      rule: contact-distance-karcher-v1
      task: plate
  task: plate
shelf:
  targets:
    closed:
      distance_m: 0.05
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.1395997037328677
      - -0.2213564131918487
      - -0.05506757829557867
      phase: closed
      position_spread_m: 0.033502412719631676
      reference: shelf
      rotation_spread_rad: 0.0009233315602628405
      rotation_xyzw:
      - -0.9999460644818585
      - -0.010384028908524781
      - -0.00019949566096240723
      - 1.6503063538376073e-05
      rule: contact-distance-karcher-v1
      task: shelf
    open:
      distance_m: 0.12
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.018274723188307453
      - -0.012044337686702452
      - 0.11079677765488377
      phase: open
      position_spread_m: 0.004211000148817012
      reference: bowl
      rotation_spread_rad: 0.0006885167918286221
      rotation_xyzw:
      - -0.9999624550084694
      - -0.008657476151125295
      - 0.00036761716139513807
      - 3.921415827790339e-05
      rule: contact-distance-karcher-v1
      task: shelf
  task: shelf
