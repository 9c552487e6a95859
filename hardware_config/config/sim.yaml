# MuJoCo physics of the Causeway simulation twin (sim_bridge). All SI units.
# Tuned values (why) are stated next to each; see sim_bridge/sim_bridge/scene.py for use.
physics:
  timestep: 0.002          # s; 50 substeps per 0.1 s policy step
  policy_dt: 0.1           # s; one action of the 7-D EE-delta policy (10 Hz)
  integrator: implicitfast # stable with stiff position servos + joint damping
  cone: elliptic           # elliptic friction cones: far less slip in two-finger grasps than pyramidal
  impratio: 10.0           # frictional-to-normal impedance ratio; 10 makes held objects stop creeping
  iterations: 50
  noslip_iterations: 3     # removes residual tangential creep of held objects
contact:
  gripper_pads:            # the two finger collision boxes
    friction: [1.5, 0.02, 0.002]   # sliding, torsional, rolling
    condim: 4                       # torsional friction so a held corn/bowl does not spin
    solref: [0.01, 1.0]             # stiffer than default (0.02) so pads do not sink into objects
    solimp: [0.95, 0.99, 0.001, 0.5, 2.0]
  objects:                 # bowl, corn
    friction: [1.0, 0.01, 0.001]
    condim: 4
    solref: [0.01, 1.0]
    solimp: [0.95, 0.99, 0.001, 0.5, 2.0]
  static:                  # table, plate, shelf, cabinet, drawer, button
    friction: [0.8, 0.005, 0.0001]
    condim: 3
arm_servo:                 # position actuators on joint1..6 (MuJoCo gainprm/biasprm); gravity
  kp: [6000.0, 6000.0, 4000.0, 1500.0, 1500.0, 800.0]  # Nm/rad (stiff: ~30 ms lag, so a 0.1 s step reaches its target)
  kv: [160.0, 160.0, 100.0, 40.0, 40.0, 20.0]          # Nm s/rad
  armature: [0.2, 0.2, 0.15, 0.05, 0.05, 0.02]        # kg m^2, reflected rotor inertia (stability)
  gravcomp: true           # bodies are gravity compensated, like the xArm controller
gripper_servo:             # position actuator on drive_joint (0 open ... 0.85 closed)
  kp: 12.0                 # Nm/rad
  kv: 0.6
  forcerange: [-6.0, 6.0]  # Nm at drive_joint: squeezing force of a few tens of N at the pads
  armature: 0.005
objects_mass:              # kg
  bowl: 0.12
  corn: 0.10
