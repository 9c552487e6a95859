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
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - 0.009921539396193202
      - 0.2720363197649516
      - 0.03680418559246319
      phase: closed
      position_spread_m: 0.018171180754376223
      reference: drawer
      rotation_spread_rad: 1.2312880229523753
      rotation_xyzw:
      - 0.9475648918591799
      - 0.3195611963329047
      - 0.0009555937777627357
      - 0.0007101793543910158
      rule: contact-distance-karcher-v1
      task: corn
    open:
      distance_m: 0.12
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.026986865418794144
      - 0.013672701521033337
      - 0.10132648302039383
      phase: open
      position_spread_m: 0.0025864190110809968
      reference: corn
      rotation_spread_rad: 1.231268953537144
      rotation_xyzw:
      - -0.9475774153003007
      - -0.3195261712381635
      - 0.0002545289259988906
      - 5.587223918820574e-05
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
      - -0.00019949566096240718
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
      - 3.92141582779034e-05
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
      - -0.00019949566096240718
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
      - 3.92141582779034e-05
      rule: contact-distance-karcher-v1
      task: shelf
  task: shelf
