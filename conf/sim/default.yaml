# The simulated robot experiment (vergnet.sim). Protocol keys first, then the simulator's parts
# (vergnet/sim/config.py documents every key; all are recorded in summary.json "settings").
defaults:
  - lighting: image_model
  - _self_

scene: single             # single | clutter
objects: test             # test | train: the object-wise split (test = random_urdfs 900-999, duck, teddy)
num_objects: 20           # the first N objects of the split
object_ids: null          # or an explicit list: [duck, r905]
trials_per_object: 10     # single: trials per object (the paper: 10)
clutter_scenes: 10        # clutter: scenes of 3-6 objects, cleared one grasp at a time
workers: 1                # processes (one pybullet connection each); results do not depend on it
crop: depth_center        # crop at the largest blob in depth (label-free) | mask_center (rendered masks) | image_center
save_failures: true       # a PNG per failed trial under failures/

camera:                   # RealSense D435-like, looking down at the table centre
  width: 640
  height: 480
  fx: 615.0
  fy: 615.0
  cx: null                # null: (width - 1) / 2
  cy: null
  distance: [0.5, 0.7]    # m above the table, per scene
  tilt_deg: [0.0, 0.0]    # e.g. [0, 15]: the view leans forward
  near: 0.05
  far: 3.0
  depth_noise: true       # structured-light noise: std noise_std_at_1m * z^2, quantised, holes
  noise_std_at_1m: 0.002
  quantization: 0.001
  edge_jump: 0.01
  edge_hole_px: 1
  dropout: 0.002
gripper:                  # own URDF: palm + two coupled prismatic fingers
  max_opening: 0.10       # m between the pads
  min_opening: 0.01
  finger_thickness: 0.01
  finger_width: 0.02
  finger_length: 0.06
  palm_height: 0.02
  palm_mass: 0.3
  finger_mass: 0.03
  grip_force: 20.0        # N, finger motor limit
  close_speed: 0.1        # m/s
  hold_force: 300.0       # N, the constraint that carries the palm
  lateral_friction: 1.0   # fingers (Bullet multiplies the two bodies' coefficients)
  spinning_friction: 0.002
  rolling_friction: 0.0
motion:                   # the grasp protocol
  approach_height: 0.15
  approach_speed: 0.15
  grasp_depth: 0.02       # fingertips this far below the surface seen at the grasp centre
  table_clearance: 0.005
  contact_stop_force: 0.5 # N: the force-guarded approach stops here
  collision_displacement: 0.01
  collision_tilt_deg: 15.0
  close_time: 0.6
  lift_height: 0.15
  lift_speed: 0.15
  shake_time: 1.0
  shake_amplitude: 0.02
  shake_frequency: 2.0
  hold_time: 0.25
  lifted_height: 0.05     # success: the object's lowest point at least this high, between the pads
  depth_window_px: 5
physics:
  time_step: 0.004166666666666667   # 1/240 s
  solver_iterations: 150
  gravity: 9.81
  settle_time: 1.0
  object_mass: [0.05, 0.25]
  object_lateral_friction: 0.8
  object_spinning_friction: 0.001
  object_rolling_friction: 0.0001
  table_lateral_friction: 0.6
world:
  size: [0.05, 0.09]      # m: an object's largest extent after scaling (fits the 0.10 m opening)
  min_aspect: 0.15        # flatter random_urdfs are left out (listed in summary settings)
  place_radius: 0.04
  drop_height: [0.02, 0.08]
  clutter_count: [3, 6]
  clutter_area: 0.22
  textures: true
  everyday: true
