# Sensor extrinsics published on /tf_static. source: nominal = the URDF's design
# poses, not measured; scripts/calibrate replaces this file.
source: nominal
frames:
  kinect1_rgb_optical_frame:
    parent: world
    xyz: [1.1, 1.1, 1.3]
    quat_xyzw: [-0.31190711954641887, -0.8067810996965754, 0.46805372968320197, 0.18095278963941033]
  kinect2_rgb_optical_frame:
    parent: world
    xyz: [-1.1, 1.1, 1.3]
    quat_xyzw: [-0.34437158450204164, 0.7828375560021505, -0.4743708203201943, 0.2086765380412447]
  kinect3_rgb_optical_frame:
    parent: world
    xyz: [-1.1, -1.1, 1.3]
    quat_xyzw: [-0.7828375560021498, 0.3443715845020433, -0.2086765380412474, 0.474370820320193]
  kinect4_rgb_optical_frame:
    parent: world
    xyz: [1.1, -1.1, 1.3]
    quat_xyzw: [-0.8067810996965761, -0.31190711954641726, 0.1809527896394075, 0.468053729683203]
  stereo_optical_frame:
    parent: tool0
    xyz: [-0.075, 0.0, -0.02]
    quat_xyzw: [-0.08121528401754156, 0.08121528401754402, -0.7024272756961749, 0.7024272756961747]
