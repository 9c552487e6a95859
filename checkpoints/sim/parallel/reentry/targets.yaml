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
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - 0.010531216859817505
      - 0.2753294110298157
      - 0.039233945310115814
      phase: closed
      position_spread_m: 0.018544324092175716
      reference: drawer
      rotation_spread_rad: 0.1894455884881808
      rotation_xyzw:
      - 0.7354881151651071
      - 0.6775363669181674
      - 0.00075015076273263
      - 0.0010682827537339876
      rule: visited-medoid-v2
      source:
      - 13
      - 62
      support: 0.7666666666666667
      task: corn
    open:
      distance_m: 0.12
      gripper_label: open
      n_demonstrations: 30
      n_short: 0
      offset_m:
      - -0.029278934001922607
      - 0.014718130230903625
      - 0.10380951128900051
      phase: open
      position_spread_m: 0.003958172726603761
      reference: corn
      rotation_spread_rad: 0.18978783723792003
      rotation_xyzw:
      - -0.739525611544607
      - -0.6731283622611605
      - 0.00021510929083982212
      - 0.00017753077443482366
      rule: visited-medoid-v2
      source:
      - 5
      - 28
      support: 0.7666666666666667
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
