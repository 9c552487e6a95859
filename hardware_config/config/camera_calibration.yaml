# Calibrated cameras of the cell (causeway_core/camera_calibration.py: format). Pose: the optical
# frame (z forward, x right, y down) in `parent`; written from the reference tags of tags.yaml by
# `causeway calibrate extrinsics` (parent link_base: a fixed camera) or `causeway calibrate
# hand-eye` (parent link6: a camera on the flange). Intrinsics: of the stream of width x height px.
cameras:
  front:
    parent: link_base
    position: [1.299381, 0.000152, 1.000537]
    orientation: [-0.64600114, -0.6460809, 0.2874856, 0.28742655]
    width: 1600
    height: 1600
    K: [1536.785702, 0.0, 799.5, 0.0, 1536.785702, 799.5, 0.0, 0.0, 1.0]
    D: [0.0, 0.0, 0.0, 0.0, 0.0]
    reprojection_rms_px: 0.2582
    source: causeway calibrate extrinsics, the MuJoCo twin (--sim, 1600 px), 1 frame(s), 2026-12-22
  wrist:
    parent: link6
    position: [0.069993, -1.5e-05, 0.030063]
    orientation: [-0.09230764, -0.09229188, 0.70103267, 0.7010811]
    width: 800
    height: 800
    K: [521.290149, 0.0, 399.5, 0.0, 521.290149, 399.5, 0.0, 0.0, 1.0]
    D: [0.0, 0.0, 0.0, 0.0, 0.0]
    reprojection_rms_px: 0.1272
    source: causeway calibrate hand-eye, the MuJoCo twin (--sim, 800 px), 6 frame(s), 2026-12-22
