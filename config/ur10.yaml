# UR10 (CB3) model, as ros-industrial universal_robot's ur_description/config/ur10/*.yaml.
# The kinematics, the URDF generator and the simulator all read this file.
model: ur10
joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
dh:            # UR DH convention: T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
  d: [0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922]
  a: [0.0, -0.612, -0.5723, 0.0, 0.0, 0.0]
  alpha: [1.5707963267948966, 0.0, 0.0, 1.5707963267948966, -1.5707963267948966, 0.0]
limits:
  # ur_description limits the elbow to +-pi; the other joints turn +-2 pi.
  position_lower: [-6.283185307179586, -6.283185307179586, -3.141592653589793, -6.283185307179586, -6.283185307179586, -6.283185307179586]
  position_upper: [6.283185307179586, 6.283185307179586, 3.141592653589793, 6.283185307179586, 6.283185307179586, 6.283185307179586]
  velocity: [2.0944, 2.0944, 3.1416, 3.1416, 3.1416, 3.1416]      # rad/s
  acceleration: [3.0, 3.0, 3.0, 3.0, 3.0, 3.0]                       # rad/s^2
  effort: [330.0, 330.0, 150.0, 54.0, 54.0, 54.0]                    # N m
# Simple geometry with the UR10's real link sizes (m), for rendering, occlusion and collision.
geometry:
  base:      {radius: 0.095, length: 0.080}
  shoulder:  {radius: 0.090, length: 0.180}
  upper_arm: {radius: 0.065, offset: 0.176}     # tube, offset along the joint axis
  elbow:     {radius: 0.075, length: 0.160}
  forearm:   {radius: 0.050, offset: 0.045}
  wrist:     {radius: 0.050, length: 0.120}
  mass: [3.7, 12.93, 3.87, 1.96, 1.96, 0.202]   # kg, shoulder .. wrist_3
