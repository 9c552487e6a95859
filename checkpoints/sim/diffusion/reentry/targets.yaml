button:
  targets:
    open:
      distance_m: 0.12
      gripper_label: closed_empty
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - 0.00991716980934143
      - 0.029048867523670197
      - 0.12103064358234406
      phase: open
      position_spread_m: 0.005302076119492731
      reference: button
      rotation_spread_rad: 0.00026373159805002586
      rotation_xyzw:
      - 0.9999812472623568
      - -0.006109242932010563
      - -0.000390619805112296
      - 0.00017230956682894922
      rule: visited-medoid-v2
      source:
      - 11
      - 18
      support: 1.0
      task: button
  task: button
corn:
  targets:
    closed:
      distance_m: 0.05
      gripper_label: holding:corn
      n_demonstrations: 45
      n_short: 0
      offset_m:
      - 0.015827685594558716
      - 0.2743310183286667
      - 0.03955770283937454
      phase: closed
      position_spread_m: 0.022029787894099512
      reference: drawer
      rotation_spread_rad: 0.21604828658435338
      rotation_xyzw:
      - 0.7356931024300503
      - 0.6773141075433793
      - 0.0006542101666291871
      - 0.0009114650958877603
      rule: visited-medoid-v2
      source:
      - 21
      - 64
      support: 0.7111111111111111
      task: corn
    open:
      distance_m: 0.12
      gripper_label: open
      n_demonstrations: 45
      n_short: 0
      offset_m:
      - -0.027494698762893677
      - 0.013856299221515656
      - 0.10243218950927258
      phase: open
      position_spread_m: 0.006542795569636612
      reference: corn
      rotation_spread_rad: 0.21961774631300873
      rotation_xyzw:
      - -0.7459117271103174
      - -0.6660447803286355
      - 0.00017762321161946608
      - 0.00012002615559634018
      rule: visited-medoid-v2
      source:
      - 5
      - 29
      support: 0.6666666666666666
      task: corn
  task: corn
plate:
  targets:
    closed:
      distance_m: 0.05
      gripper_label: holding:bowl
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - 0.1353776752948761
      - -0.21662136912345886
      - 0.05457820184528828
      phase: closed
      position_spread_m: 0.034279932669393554
      reference: plate
      rotation_spread_rad: 0.0009413084595151501
      rotation_xyzw:
      - 0.9999456696352174
      - 0.010422746022570782
      - 0.00015499777960453336
      - 1.0900188816066175e-05
      rule: visited-medoid-v2
      source:
      - 15
      - 57
      support: 1.0
      task: plate
    open:
      distance_m: 0.12
      gripper_label: open
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.01960831880569458
      - -0.013160992413759232
      - 0.11500550620257854
      phase: open
      position_spread_m: 0.00492734480093924
      reference: bowl
      rotation_spread_rad: 0.0008814055853545527
      rotation_xyzw:
      - -0.9999655783268049
      - -0.008286620243359875
      - 0.00041528335932135665
      - 4.032632448703933e-05
      rule: visited-medoid-v2
      source:
      - 7
      - 22
      support: 1.0
      task: plate
  task: plate
shelf:
  targets:
    closed:
      distance_m: 0.05
      gripper_label: holding:bowl
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.1459594964981079
      - -0.22585534304380417
      - -0.05260699242353439
      phase: closed
      position_spread_m: 0.034408345990643664
      reference: shelf
      rotation_spread_rad: 0.0017920428648587631
      rotation_xyzw:
      - -0.9999537269737728
      - -0.00961795616455931
      - -0.00019203668836279036
      - 4.418583833943292e-05
      rule: visited-medoid-v2
      source:
      - 26
      - 56
      support: 1.0
      task: shelf
    open:
      distance_m: 0.12
      gripper_label: open
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.01960831880569458
      - -0.013160992413759232
      - 0.11500550620257854
      phase: open
      position_spread_m: 0.00492734480093924
      reference: bowl
      rotation_spread_rad: 0.0008814055853545527
      rotation_xyzw:
      - -0.9999655783268049
      - -0.008286620243359875
      - 0.00041528335932135665
      - 4.032632448703933e-05
      rule: visited-medoid-v2
      source:
      - 7
      - 22
      support: 1.0
      task: shelf
  task: shelf
