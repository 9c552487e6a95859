# AprilTag fiducials of the cell (causeway_core/tags.py: format and checks). Read by
# `ros2 run causeway_ros tag_localizer` (object poses on /causeway/objects), by
# `causeway calibrate extrinsics` / `hand-eye` (the cameras' poses from the reference tags) and by the MuJoCo
# twin, which mounts every tag exactly where this file says. SI units: m; quaternions x, y, z, w.
#
# size: edge of the tag's black square (the detected corners), not of the printed sheet; print
# each tag with a white margin of at least one cell (1/8 of size) on every side.
# Tag frame (OpenCV's marker frame): origin at the tag's centre, x to the right of the printed
# image, y toward its top, z out of the printed face.
family: tag36h11

# One tag per object of the task library. pose: the tag's frame in the object's frame
# (the frames of /causeway/objects: sim_bridge/sim_bridge/scene.py names them).
objects:
  button: {id: 0, size: 0.032, position: [0.0, 0.0, 0.0006], orientation: [0.0, 0.0, 0.0, 1.0]}   # card on the cap
  bowl:   {id: 1, size: 0.040, position: [0.0, 0.0, 0.0231], orientation: [0.0, 0.0, 0.0, 1.0]}   # card on the rim
  plate:  {id: 2, size: 0.050, position: [0.0, 0.0, 0.0010], orientation: [0.0, 0.0, 0.0, 1.0]}
  shelf:  {id: 3, size: 0.060, position: [0.0, 0.0, 0.0006], orientation: [0.0, 0.0, 0.0, 1.0]}
  corn:   {id: 4, size: 0.028, position: [0.0, 0.0, 0.0226], orientation: [0.0, 0.0, 0.0, 1.0]}   # card on the cob
  # The tray is hidden under the cabinet's top from the front camera: its tag sits on the cabinet
  # top, and this offset holds for the tray pulled out 0.15 m (the cell's drawer position).
  drawer: {id: 5, size: 0.060, position: [0.15, 0.0, 0.1306], orientation: [0.0, 0.0, 0.0, 1.0]}

# Reference tags fixed to the table for `causeway calibrate extrinsics` and `hand-eye`: their poses in link_base
# (teach a tag's centre with the TCP as for an object: `causeway scene teach` prints it).
reference:
  - {id: 20, size: 0.060, position: [0.10, 0.55, 0.0006], orientation: [0.0, 0.0, 0.0, 1.0]}
  - {id: 21, size: 0.060, position: [0.40, 0.55, 0.0006], orientation: [0.0, 0.0, 0.0, 1.0]}
  - {id: 22, size: 0.060, position: [0.66, 0.55, 0.0006], orientation: [0.0, 0.0, 0.0, 1.0]}
  - {id: 23, size: 0.060, position: [0.10, -0.55, 0.0006], orientation: [0.0, 0.0, 0.0, 1.0]}
  - {id: 24, size: 0.060, position: [0.25, -0.56, 0.0006], orientation: [0.0, 0.0, 0.0, 1.0]}
  - {id: 25, size: 0.060, position: [0.79, -0.40, 0.0006], orientation: [0.0, 0.0, 0.0, 1.0]}
