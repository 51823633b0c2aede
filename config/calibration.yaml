# Sensor extrinsics published on /tf_static. source: calibrated = measured by
# scripts/calibrate (marker + AprilGrid + hand-eye); residual_m per frame.
source: calibrated
frames:
  kinect1_ir_optical_frame:
    parent: world
    xyz: [1.1090079105775386, 1.096098569979377, 1.2739964079512036]
    quat_xyzw: [-0.30903139031906035, -0.8043147964725682, 0.4739279154507432, 0.18157543591927075]
    residual_m: 0.011459787312000345
  kinect2_ir_optical_frame:
    parent: world
    xyz: [-1.1208499541961279, 1.1211252498746282, 1.2785785480570069]
    quat_xyzw: [-0.34665067583464243, 0.7784635626447906, -0.48302073715735105, 0.20129271733904147]
    residual_m: 0.01108981963859658
  kinect3_ir_optical_frame:
    parent: world
    xyz: [-1.097441147897096, -1.1109179840420493, 1.3327108450846974]
    quat_xyzw: [-0.7873844178658557, 0.3382617731287366, -0.2063701686772286, 0.47224580974528835]
    residual_m: 0.008940898455186497
  kinect4_ir_optical_frame:
    parent: world
    xyz: [1.0740817327479963, -1.0684274214818794, 1.2975682791817065]
    quat_xyzw: [-0.8091488594057582, -0.3272376438218011, 0.1819229862204766, 0.4528771079144331]
    residual_m: 0.013652284057718234
  stereo_optical_frame:
    parent: tool0
    xyz: [-0.08158400936948228, 0.0005525948394446116, -0.020375778371346385]
    quat_xyzw: [-0.09192127390693379, 0.08016268004861361, -0.7102621239449519, 0.6932908043670823]
    residual_m: 0.0015170996815078261
# the ball's stereo offset measured again for the tracker's sphere model (the same procedure,
# --kinect-fit rigid --no-stereo-depth-scale, as these frames were fitted); the frames predate it
center_offsets_m:
  stereo: {ball: 0.014983615875804792}
