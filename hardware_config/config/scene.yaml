# Calibrated object poses of the cell in link_base (m; quaternion x, y, z, w), published on
# /causeway/objects by `ros2 run causeway_ros scene_publisher` (causeway_core/scene.py: format, checks).
# Update an object's position by touching it with the TCP: `causeway scene teach OBJECT`.
# These values are the MuJoCo twin's layout (init_index 0); teach every object on the real cell.
frame_id: link_base
objects:
  button: {position: [0.282, -0.115, 0.05], orientation: [0.0, 0.0, 0.0, 1.0]}
  bowl: {position: [0.418, 0.106, 0.022], orientation: [0.0, 0.0, 0.0, 1.0]}
  plate: {position: [0.273, 0.29, 0.012], orientation: [0.0, 0.0, 0.0, 1.0]}
  shelf: {position: [0.537, 0.297, 0.12], orientation: [0.0, 0.0, 0.0, 1.0]}
  corn: {position: [0.47, -0.114, 0.022], orientation: [0.0, 0.0, 0.597, 0.803]}
  drawer: {position: [0.469, -0.369, 0.02], orientation: [0.0, 0.0, 0.0, 1.0]}
