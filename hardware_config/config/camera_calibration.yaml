# Calibrated cameras of the cell (causeway_core/camera_calibration.py: format). Pose: the optical
# frame (z forward, x right, y down) in `parent`; written by `causeway calibrate extrinsics` from
# the reference tags of tags.yaml. Intrinsics: of the stream of width x height px.
# front: from the MuJoCo twin (--sim, 1600 px), 2026-12-22.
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
