button:
  targets:
    open:
      distance_m: 0.12
      gripper_label: closed_empty
      n_demonstrations: 60
      n_short: 0
      offset_m:
      - 0.009036257863044739
      - 0.030589856207370758
      - 0.12122602760791779
      phase: open
      position_spread_m: 0.011508879205826902
      reference: button
      rotation_spread_rad: 0.1332685021912692
      rotation_xyzw:
      - -0.9998950526114191
      - 0.013349986853989377
      - 0.0009300601239040464
      - 0.005549468656702697
      rule: visited-medoid-v2
      source:
      - 48
      - 19
      support: 0.8833333333333333
      task: button
  task: button
corn:
  targets:
    closed:
      distance_m: 0.05
      gripper_label: holding:corn
      n_demonstrations: 60
      n_short: 0
      offset_m:
      - 0.009421676397323608
      - 0.271736204624176
      - 0.053127873688936234
      phase: closed
      position_spread_m: 0.02006478787506763
      reference: drawer
      rotation_spread_rad: 0.2231112329796346
      rotation_xyzw:
      - -0.6666871330741629
      - 0.7447643304003899
      - 0.02921950640251284
      - 0.0007610533527382167
      rule: visited-medoid-v2
      source:
      - 21
      - 58
      support: 0.75
      task: corn
    open:
      distance_m: 0.12
      gripper_label: open
      n_demonstrations: 60
      n_short: 0
      offset_m:
      - -0.02783241868019104
      - 0.013625279068946838
      - 0.11283369921147823
      phase: open
      position_spread_m: 0.00969509095403459
      reference: corn
      rotation_spread_rad: 0.22169371482976194
      rotation_xyzw:
      - 0.6446934921640853
      - -0.7643240670325817
      - -0.011801299608313016
      - 0.00630484286916375
      rule: visited-medoid-v2
      source:
      - 23
      - 27
      support: 0.6166666666666667
      task: corn
  task: corn
plate:
  targets:
    closed:
      distance_m: 0.05
      gripper_label: holding:bowl
      n_demonstrations: 60
      n_short: 0
      offset_m:
      - 0.13225704431533813
      - -0.22198696434497833
      - 0.06118770129978657
      phase: closed
      position_spread_m: 0.03550813343578941
      reference: plate
      rotation_spread_rad: 0.18599728536385174
      rotation_xyzw:
      - -0.9994962343708191
      - 0.02563745747629547
      - 0.011435869296642354
      - 0.014806050997272393
      rule: visited-medoid-v2
      source:
      - 37
      - 58
      support: 0.8333333333333334
      task: plate
    open:
      distance_m: 0.12
      gripper_label: open
      n_demonstrations: 60
      n_short: 0
      offset_m:
      - -0.018734991550445557
      - -0.013564057648181915
      - 0.11577390506863594
      phase: open
      position_spread_m: 0.010356098936967898
      reference: bowl
      rotation_spread_rad: 0.15722783750560893
      rotation_xyzw:
      - -0.9997324979723707
      - -0.020570708513201343
      - -0.002261868686219211
      - 0.010327748991673094
      rule: visited-medoid-v2
      source:
      - 36
      - 24
      support: 0.8666666666666667
      task: plate
  task: plate
shelf:
  targets:
    closed:
      distance_m: 0.05
      gripper_label: holding:bowl
      n_demonstrations: 60
      n_short: 0
      offset_m:
      - -0.1456514298915863
      - -0.2172170951962471
      - -0.04022795706987381
      phase: closed
      position_spread_m: 0.0345585548860327
      reference: shelf
      rotation_spread_rad: 0.16039627740558346
      rotation_xyzw:
      - 0.9999474565667441
      - 0.008913435290276312
      - -0.0040099514834367475
      - 0.003091126999338793
      rule: visited-medoid-v2
      source:
      - 40
      - 59
      support: 0.8666666666666667
      task: shelf
    open:
      distance_m: 0.12
      gripper_label: open
      n_demonstrations: 60
      n_short: 0
      offset_m:
      - -0.021215200424194336
      - -0.017160288989543915
      - 0.11816140823066235
      phase: open
      position_spread_m: 0.010842816883346118
      reference: bowl
      rotation_spread_rad: 0.15324829327702763
      rotation_xyzw:
      - 0.9999697218774539
      - -0.006149790256142442
      - 0.00032750138814069586
      - 0.004756905609086935
      rule: visited-medoid-v2
      source:
      - 59
      - 22
      support: 0.85
      task: shelf
  task: shelf
