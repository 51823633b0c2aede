# The workcell's design: what a CAD drawing of the cell would give. `world` is the table centre
# on the table top, z up, +x toward the operator's side. Lengths in m, angles in rad.
# urdf/workcell.urdf is generated from this file and config/ur10.yaml:
#   python -m hybrid_vs.description --output urdf/workcell.urdf
table:
  size: [1.8, 1.8, 0.05]        # x, y, thickness
  height: 0.75                  # table top above the floor
  color: [0.55, 0.45, 0.35, 1.0]
# The inverted UR10: base_link pose in world (rpy roll pi: mounted upside down under a gantry).
arm_mount:
  xyz: [-0.70, 0.0, 1.45]
  rpy: [3.141592653589793, 0.0, 0.0]
  gantry_color: [0.3, 0.3, 0.32, 1.0]
# The TCP speed limit (m/s): ISO 10218-1's reduced speed, 250 mm/s, since a person shares the cell
# in every scenario. The launch files' tcp_speed_limit arg and every node's ~tcp_speed_limit
# default to it (tests/unit/test_config_defaults.py checks the launch files agree).
tcp_speed_limit_mps: 0.25
# Servo limits of the paper (eq. 2 constraints): tip position box and the goal yaw limit.
bounds:
  lower: [-0.9, -0.9, 0.2]
  upper: [0.9, 0.9, 1.2]
  yaw_limit: 0.7853981633974483
# Four Kinect v2 on poles at the table corners, each aimed at a point of the cell. These are the
# design poses; the real (simulated) mounts differ from them by an error only calibration finds.
kinects:
  kinect1: {position: [1.10, 1.10, 1.30], look_at: [0.10, 0.0, 0.45]}
  kinect2: {position: [-1.10, 1.10, 1.30], look_at: [0.10, 0.0, 0.45]}
  kinect3: {position: [-1.10, -1.10, 1.30], look_at: [0.10, 0.0, 0.45]}
  kinect4: {position: [1.10, -1.10, 1.30], look_at: [0.10, 0.0, 0.45]}
kinect_body:
  size: [0.066, 0.249, 0.045]    # depth, width, height of the Kinect v2 box
  color: [0.05, 0.05, 0.05, 1.0]
# The EinH stereo sensor on the wrist bracket: its optical frame in tool0, looking along
# tool0's z (the tool's axis) and tilted so that its axis meets the tool axis at `aim_at_z`.
stereo:
  mount_xyz: [-0.075, 0.0, -0.02]   # in tool0 (tool0 -x is "up" in the home pose)
  aim_at_z: 0.30                    # m along tool0 z
  body_size: [0.04, 0.10, 0.03]    # along the optical axis, across, thickness
  color: [0.1, 0.1, 0.12, 1.0]
  hfov: 0.7853981633974483          # 45 deg wide view frustum
  range: [0.20, 0.40]               # m from the sensor
  correlation_window_px: 15         # stereo_image_proc's correlation_window_size (its default): the block
                                    # matcher spreads the nearer disparity up to half of it across a depth
                                    # edge, so the trackers' self-filter widens the tool's pixels by 7 px
# Tool tips for the four tasks; `tip` is the one in use. Offsets along tool0 z (m).
tools:
  touch:   {length: 0.26, radius: 0.006, color: [0.75, 0.75, 0.78, 1.0]}
  pointer: {length: 0.28, radius: 0.005, color: [0.9, 0.9, 0.2, 1.0]}
  straw:   {length: 0.30, radius: 0.004, color: [0.95, 0.95, 0.95, 1.0]}
  gripper:
    length: 0.17                 # tool0 to the grasp point between the fingertips
    body_size: [0.09, 0.12, 0.10]
    finger_size: [0.02, 0.015, 0.06]
    finger_travel: 0.0425        # each finger, m (85 mm stroke)
    color: [0.15, 0.15, 0.15, 1.0]
default_tool: touch
