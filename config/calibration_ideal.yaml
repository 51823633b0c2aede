# Sensor extrinsics published on /tf_static. source: calibrated = measured by
# scripts/calibrate (marker + AprilGrid + hand-eye); residual_m per frame.
source: calibrated
frames:
  kinect1_ir_optical_frame:
    parent: world
    xyz: [1.1168695459964342, 1.0978772649207138, 1.3134010902428916]
    quat_xyzw: [-0.31163649184685493, -0.8069202334735551, 0.4670797199042847, 0.18330021553316167]
    residual_m: 0.010356384444769372
  kinect2_ir_optical_frame:
    parent: world
    xyz: [-1.1062553587408899, 1.130708812407832, 1.302148998970402]
    quat_xyzw: [-0.34192743418740884, 0.7828456028433575, -0.4784020877693536, 0.20339575776490332]
    residual_m: 0.012973533395079175
  kinect3_ir_optical_frame:
    parent: world
    xyz: [-1.0909145607196757, -1.0999777467784542, 1.3324180417750486]
    quat_xyzw: [-0.7842407517045438, 0.340843788394763, -0.20591499529811313, 0.47580560104939523]
    residual_m: 0.009587343870366994
  kinect4_ir_optical_frame:
    parent: world
    xyz: [1.080276824758136, -1.063126925730868, 1.3133740746200528]
    quat_xyzw: [-0.8074740089193202, -0.32792292585697386, 0.1777030981978425, 0.4570272295039446]
    residual_m: 0.007970081910344812
  stereo_optical_frame:
    parent: tool0
    xyz: [-0.074510273459646, 0.0017159665802259836, -0.023033215191357658]
    quat_xyzw: [-0.08297005644514527, 0.07712237580143268, -0.7159190475144473, 0.6889325266600775]
    residual_m: 0.0004282583912138971
# the ball's stereo offset measured again for the tracker's sphere model (the same procedure,
# --kinect-fit rigid --no-stereo-depth-scale, as these frames were fitted); the frames predate it
center_offsets_m:
  stereo: {ball: 0.007826006085935004}
