# Simulation layout of the Causeway cell (sim_bridge only; the task names, instructions, o_B and
# d_B are the shared task library hardware_config/config/tasks.yaml).
# World frame = link_base (robot base on the table top, z = 0 is the table surface). SI units.
# All objects of all four tasks are present in every scene; one layout serves all tasks, and each
# initial-state index 0..7 is a different nominal placement of the movable/placeable objects.
table:
  center: [0.35, 0.0]          # m, xy of the table-top centre
  half_size: [0.48, 0.62]      # m
  thickness: 0.04
objects:
  bowl:                        # small bowl, grasped across its outer wall (collision: cylinder)
    nominal_xy: [0.40, 0.08]
    yaw: 0.0
    radius: 0.032              # outer radius, m (64 mm < 89 mm gripper opening)
    height: 0.045
  corn:                        # corn cob lying on the table (capsule), axis along its local x
    nominal_xy: [0.47, -0.10]
    yaw: 1.5708                # rad about world z of the cob axis; pi/2 = along world y
    radius: 0.022
    half_length: 0.045         # cylinder half-length; total length 0.134 m
  plate:                       # static, flat disc
    nominal_xy: [0.27, 0.30]
    radius: 0.085
    height: 0.012
  shelf:                       # raised platform: top board on four legs
    nominal_xy: [0.55, 0.30]
    half_size: [0.085, 0.085]
    top_height: 0.12           # m, height of the top surface above the table
    board_thickness: 0.014
  button:                      # cap on a vertical slide joint with a spring
    nominal_xy: [0.26, -0.12]
    base_half_size: [0.040, 0.040, 0.015]
    cap_radius: 0.024
    cap_half_height: 0.010
    travel: 0.012              # m, slide range (down)
    stiffness: 250.0           # N/m spring
    damping: 2.0               # N s/m
  drawer:                      # cabinet with a sliding drawer, left pulled out toward the robot (-x)
    nominal_xy: [0.62, -0.36]  # cabinet centre
    cabinet_half_size: [0.11, 0.125, 0.075]
    tray_inner_half_size: [0.10, 0.11]   # inner x/y half extents of the drawer tray
    tray_floor_height: 0.02    # m above the table
    tray_wall_height: 0.075    # m, wall top above the table
    open_distance: 0.15        # m the drawer is pulled out at reset (slide joint position)
    slide_range: [0.0, 0.18]
initial_states:
  count: 8
  nominal_seed: 5              # fixed: nominal placement k uses offsets drawn from rng(nominal_seed, k)
  nominal_offset:              # uniform +- range of the nominal placements around nominal_xy (m, rad)
    bowl: {xy: 0.035, yaw: 0.0}
    corn: {xy: 0.030, yaw: 0.30}
    plate: {xy: 0.020, yaw: 0.0}
    shelf: {xy: 0.015, yaw: 0.0}
    button: {xy: 0.020, yaw: 0.0}
    drawer: {xy: 0.015, yaw: 0.0}
  seed_noise:                  # gaussian sigma of the per-seed variation added on top (m, rad)
    xy: 0.004
    yaw: 0.04
success:                       # predicate parameters (see sim_bridge/sim_bridge/tasks.py)
  button_pressed_travel: 0.006 # m of cap travel that counts as "pressed" (latched)
  rest_height_tol: 0.02        # m, object bottom vs. support surface
  rest_xy_margin: 0.01         # m, object centre inside the support by this margin
  rest_max_tilt: 0.35          # rad, bowl axis vs. world z
  rest_max_speed: 0.05         # m/s
  drawer_inner_margin: 0.005   # m
