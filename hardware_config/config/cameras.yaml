# Cameras of the Causeway xArm 6 cell (real robot and MuJoCo twin share these names and sizes).
# Images are rgb8, width x height in pixels; fovy is the vertical field of view in degrees.
# Poses are in the frame named by `parent`: `link_base` (world) for the front camera, `link6`
# (the flange; +z points out of the gripper) for the wrist camera. `lookat` (world, m) orients the
# front camera; the wrist camera looks along the flange +z with the image "up" pointing along -x of
# the flange. Topics: /camera/<name>/image_raw and /camera/<name>/camera_info.
rate_hz: 10.0            # publication rate (= policy step rate)
cameras:
  front:
    parent: link_base
    width: 224
    height: 224
    fovy_deg: 55.0
    pos: [1.30, 0.0, 1.00]      # m, across the table from the robot, looking back at it
    lookat: [0.30, 0.0, 0.10]   # m
  wrist:
    parent: link6
    width: 224
    height: 224
    fovy_deg: 75.0
    pos: [0.07, 0.0, 0.03]      # m, on the gripper body, offset along flange +x
    tilt_deg: 15.0              # rotated about the flange y axis toward the fingertips
