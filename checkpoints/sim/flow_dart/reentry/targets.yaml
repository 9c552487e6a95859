button:
  targets:
    open:
      distance_m: 0.12
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - 0.00600833312101362
      - 0.022242523575611583
      - 0.11050781591024282
      phase: open
      position_spread_m: 0.0030716949359940243
      reference: button
      rotation_spread_rad: 0.00021338670061854344
      rotation_xyzw:
      - 0.999978515044127
      - -0.006542340861580746
      - -0.0003769691484453104
      - 0.00015849433648957854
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
      - 0.00980730044132591
      - 0.27187577313676764
      - 0.03719161233956806
      phase: closed
      position_spread_m: 0.018499783279912536
      reference: drawer
      rotation_spread_rad: 1.2560952923930995
      rotation_xyzw:
      - 0.9623988701644455
      - 0.27163764833742
      - 0.0009839119751580178
      - 0.0006592640900610717
      rule: contact-distance-karcher-v1
      task: corn
    open:
      distance_m: 0.12
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.02730097182047747
      - 0.013895128799328969
      - 0.101641711155017
      phase: open
      position_spread_m: 0.0022651136513693344
      reference: corn
      rotation_spread_rad: 1.2560947349444698
      rotation_xyzw:
      - -0.9624140684442914
      - -0.2715862533338656
      - 0.00025736414124906843
      - 4.030234302668574e-05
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
      - 0.13850272288101995
      - -0.22451891007205127
      - 0.052432122178885286
      phase: closed
      position_spread_m: 0.032491629020972475
      reference: plate
      rotation_spread_rad: 0.0007499764339317476
      rotation_xyzw:
      - -0.999945636774618
      - -0.0104257785011375
      - -0.0001631734206999972
      - 3.533220418293105e-06
      rule: contact-distance-karcher-v1
      task: plate
    open:
      distance_m: 0.12
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.017916437987716242
      - -0.011823327110847714
      - 0.11035301413452286
      phase: open
      position_spread_m: 0.004285957050682279
      reference: bowl
      rotation_spread_rad: 0.0006426612051446258
      rotation_xyzw:
      - -0.9999624408250374
      - -0.008658974093259818
      - 0.00037090742793311615
      - 3.9173536810855654e-05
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
      - -0.14103371014020757
      - -0.2217017193851896
      - -0.05556787503459757
      phase: closed
      position_spread_m: 0.030454132723969744
      reference: shelf
      rotation_spread_rad: 0.0007499764339317476
      rotation_xyzw:
      - -0.999945636774618
      - -0.0104257785011375
      - -0.0001631734206999972
      - 3.533220418293105e-06
      rule: contact-distance-karcher-v1
      task: shelf
    open:
      distance_m: 0.12
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.017916437987716242
      - -0.011823327110847714
      - 0.11035301413452286
      phase: open
      position_spread_m: 0.004285957050682279
      reference: bowl
      rotation_spread_rad: 0.0006426612051446258
      rotation_xyzw:
      - -0.9999624408250374
      - -0.008658974093259818
      - 0.00037090742793311615
      - 3.9173536810855654e-05
      rule: contact-distance-karcher-v1
      task: shelf
  task: shelf
