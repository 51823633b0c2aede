# The pybullet bridge: what stands in for the UR10, the sensors and the targets.
# Times in s (simulated unless said), rates in Hz, lengths in m, angles in rad.
physics_dt: 0.004              # 250 Hz physics step
joint_state_rate: 125.0        # the CB3's control loop
clock_rate: 250.0              # /clock (Hz of sim time), every physics step: each node's sim-time
                               # resolution (the runner's and the bag's 50 Hz sampling rest on it)
truth_rate: 50.0               # /sim/target_truth
velocity_timeout: 0.0          # s; 0: the last velocity command persists, as the UR driver's velocity controller (../shared/DRIVERS.md)
real_time_factor: 1.0          # sim s per wall s; 0 runs as fast as it can
lockstep:                      # the clock waits, after a camera's frame, until its tracker has processed it
  enabled: true                # (perception/processed; hybrid_vs.sim.pacing), so that the results do not
                               # depend on the CPU; false: the clock runs as real_time_factor says
  timeout_s: 1.0               # wall s one frame is waited for; then that camera is left out until it answers
  processing_s: 0.0            # sim s a tracker has for a frame before the clock waits for it. 0: the clock
                               # waits from the frame's publication, as the in-process pipeline processes a
                               # frame in the step that publishes it (the runners agree); 0.03 (the trackers'
                               # cores take about 10 ms a Kinect frame, 22 ms a stereo one) runs the graph
                               # about twice as fast, with each estimate 0-30 ms later as the CPU allows
render_workers: 2              # processes that render the cameras in parallel
renderer: gl                   # gl: OpenGL on the CPU (Mesa llvmpipe); tinyrenderer: pybullet's, the reference
seed: 7                        # every noise draw of a run (the cell as built has its own seed)
kinect:
  rate: 5.0                    # Hz: the paper's EtoH detection rate
  latency: 0.10                # s from capture to publication (rendering happens meanwhile)
  width: 512
  height: 424
  fx: 365.0                    # 70.1 x 60.3 deg, the Kinect v2 depth camera's field of view
  fy: 365.0
  near: 0.3
  far: 6.0
  color_noise_sigma: 3.0       # grey levels
  # The plumb_bob D the bridge's sd camera_info carries, as kinect2_bridge's does although its
  # sd images are already rectified (DRIVERS.md; kinect2_bridge.cpp:606-619): the IR camera's
  # factory radial distortion, of the size libfreenect2 reads from a Kinect v2 (k1, k2, p1, p2, k3).
  # Consumers must use K (or P) and never apply D again; the images are rendered undistorted.
  camera_info_d: [0.09, -0.27, 0.0, 0.0, 0.09]
  # KinectNoiseParams overrides (hybrid_vs.sim.camera_models). The per-camera systematic depth
  # distortion is set so that the registration residual of calibration comes out near the
  # paper's ~3 cm (more toward the image corners), not smaller.
  noise:
    depth_scale_error_min: 0.005
    depth_scale_error_max: 0.015
    radial_error_min: 0.025
    radial_error_max: 0.045
stereo:
  rate: 10.0
  latency: 0.10
  width: 720
  height: 480
  hfov: 0.7853981633974483     # 45 deg
  near: 0.05
  far: 5.0
  color_noise_sigma: 2.0
  baseline_error: 0.015        # sigma of the hidden error of the factory baseline (relative)
  noise: {}                    # StereoParams overrides
# Which world runs: paper, with the real cell's error sources below (each as its `enabled` says);
# ideal, with all of them off (the sensor models, mount errors and calibration above and below
# stay: the world as it was before these sources, the error budget's zero row).
world: paper
# The real cell's error sources (hybrid_vs.sim.errors). Each: its values, `source` (where they
# come from; "no figure" where none was found, then why the chosen value) and `enabled`.
errors:
  arm_kinematics:              # hidden per-joint origin deviations, the kind a UR's factory calibration corrects
    enabled: true
    length_sigma_m: 0.0002     # per axis
    angle_sigma_rad: 0.0015    # roll and pitch of each joint origin (the DH alphas)
    joint_offset_sigma_rad: 0.00005
    source: "a real UR5's factory DH deltas: lengths 0.04-0.39 mm, alpha -3.2..1.3 mrad, theta 0.02-0.08 mrad (ros-industrial-attic/ur_modern_driver #179); nominal kinematics are 'off in the magnitude of centimeters' (Universal_Robots_ROS_Driver ur_calibration/README.md)"
  joint_state_noise:           # /joint_states rounded to the encoders' step
    enabled: true
    resolution_rad: 0.000024
    source: "no figure found; chosen 2 pi / 2^18, a third of the 7.7e-5 rad that the UR10's +-0.1 mm repeatability is over its 1.3 m reach"
  arm_response:                # a command moves the arm this late, and the joints lag the reference
    enabled: true
    latency_s: 0.016
    lag_s: 0.034
    source: "latency: two 8 ms CB3 control cycles (Universal_Robots_ROS_Driver #243, PR #1); lag: servoj's tracking lag, about 34 ms (Universal_Robots_Client_Library #86)"
  camera_timing:               # a frame's stamp is off its capture by a normal error; its delivery is late by up to delivery_jitter_s more
    enabled: true
    kinect_stamp_jitter_s: 0.008
    stereo_stamp_jitter_s: 0.008
    delivery_jitter_s: 0.030
    source: "USB camera frames arrive 18-47 ms apart under load for a 33 ms period (stereolabs/zed-ros-wrapper #581; ros-drivers/usb_cam #75, #385); no figure for the stamp error itself: chosen a quarter of that spread"
  clock_offset:                # the EtoH workstation's clock against the control host's
    enabled: true
    etoh_offset_s: 0.00005
    source: "chrony over a LAN keeps clocks within tens of microseconds (chrony documentation)"
  kinect_wiggling:             # the ToF 'wiggling' error: a bias harmonic in distance, its phase per sensor
    enabled: true
    amplitude_m: 0.003
    period_m: 0.47
    source: "harmonic in distance (Corti et al., RAS 2016); period: a quarter of the 1.87 m unambiguous range of the 80 MHz modulation, where 4-phase sampling aliases the odd harmonics; amplitude: no figure for the Kinect v2, chosen twice the axial noise at 2 m"
  kinect_correlated_noise:     # a per-frame noise field, smooth over correlation_px, that does not average out over a blob
    enabled: true
    sigma_gain: 1.0            # its std as a multiple of the axial sigma_z
    correlation_px: 24
    source: "no figure found; chosen as large as the axial noise itself (Fankhauser et al. 2015), so half a pixel's variance is shared with its neighbours over the size of a ball at 2 m"
  kinect_material_bias:        # ToF reads dark (low-amplitude) surfaces farther: dark_bias_m at black, linear to 0 at white
    enabled: true
    dark_bias_m: 0.006
    source: "material offsets (Corti et al., RAS 2016; Lachat et al. 2015, ISPRS XL-5/W4); no figure for the Kinect v2's amplitude dependence: chosen under the 22.8 mm offsets that kinect2_calibration fits (iai_kinect2 #387)"
  kinect_multipath:            # multipath: a pixel that lies beyond its neighbourhood's mean depth (a concave corner) reads farther
    enabled: true
    gain: 0.03                 # times its depth beyond the mean over window_px
    window_px: 31
    source: "concave-corner distortion (Corti et al., RAS 2016); no figure: chosen so that a corner 10 cm deep reads 3 mm farther"
  kinect_flying_pixels:        # fewer pixels dropped at depth edges, so blended depths (flying pixels) survive
    enabled: true
    edge_dropout_prob: 0.5
    source: "no figure for libfreenect2's edge-aware filter; chosen: half of the edge pixels survive (the ideal world drops 90 %)"
  kinect_registration:         # colour-to-depth registration error: each Kinect's colour is shifted by a fixed sub-pixel offset
    enabled: true
    sigma_px: 0.5
    source: "after calibration < 1 px expected, 0.2-0.3 px good (iai_kinect2 #276, #326)"
  kinect_intrinsics:           # the depth camera's true intrinsics differ from the factory ones its camera_info gives
    enabled: true
    focal_sigma_rel: 0.005
    principal_sigma_px: 2.0
    source: "no figure found for the Kinect v2's factory intrinsics; chosen: 0.5 % of focal length (lateral positions scaled by 0.5 %: 5 mm at 1 m off the axis) and 2 px of principal point"
  stereo_block_matching:       # block matching: a block of block_px snaps to one plane as a whole
    enabled: true
    block_px: 15
    pixel_noise_std: 0.05      # per-pixel noise left within a block (plane steps)
    source: "stereo_image_proc's correlation_window_size 15 (image_pipeline stereo_image_proc/cfg/Disparity.cfg); matching accuracy 1/20 px at best (Sabater, Morel, Almansa 2011)"
  stereo_edge_fattening:       # the nearer surface's disparity spreads this far into what lies behind it
    enabled: true
    fattening_px: 7
    source: "foreground fattening by up to half the correlation window (Fattening-Free Block Matching, JMIV)"
  stereo_specular:             # glossy surfaces: a view-dependent false match at the highlight, in some frames
    enabled: true
    on_prob: 0.5               # per frame
    peak_bias_m: 0.02          # toward the camera, at the highlight's centre
    exponent: 20.0             # (n . h)^exponent: the highlight's extent
    source: "specular reflections give view-dependent false matches (Bhat & Nayar, ICCV 1995); no figure: chosen peak a little above the plane step x 3"
  stereo_half_occlusion:       # what the left camera sees and the right one cannot has no match
    enabled: true
    source: "geometry of the baseline: half-occluded pixels have no correspondence (Belhumeur & Mumford, CVPR 1992; Egnal & Wildes, PAMI 2002); a block matcher's uniqueness test rejects most of them (stereo_image_proc's uniqueness_ratio 15, Disparity.cfg), the rest are the fattening above"
  stereo_motion_blur:          # the wrist cameras' exposure smears what moves against them, the arm's own motion included
    enabled: true
    exposure_s: 0.010
    source: "no figure for the paper's wrist stereo; chosen 10 ms, an auto-exposure under workcell lighting of a third of a 30 fps frame (the Kinect's colour: 20 ms, motion_blur); the matcher sees the blurred images"
  color_specular:              # the glossy ball's highlight in the colour images: the light's reflection, saturated at its centre
    enabled: true
    peak_fraction: 1.0         # toward white at the lobe's centre
    exponent: 20.0             # (n . h)^exponent, as stereo_specular's lobe
    source: "a dielectric's specular reflection of the lamp is far brighter than its diffuse colour, so the spot's centre clips to white (Shafer's dichromatic model, Color Res. Appl. 1985); the lobe is the one stereo_specular uses"
  shadows:                     # the arm, the person and the gantry shadow what lies under them
    enabled: true
    map_px: 256
    half_extent_m: 1.3
    source: "the renderer's own light (TinyRenderer's direction, ambient 0.6, diffuse 0.35): a shadow keeps the ambient part only; no figure for the real cell's lamps, whose several sources make softer shadows; the map's 10 mm cells over the 1.8 m table, corners included"
  lighting:                    # the colour images' brightness: a slow drift and a per-frame auto-exposure wobble
    enabled: true
    gain_amplitude: 0.08
    period_s: 40.0
    frame_sigma: 0.01
    source: "no figure found; chosen: daylight through windows and auto-exposure (libfreenect2: exposure is automatic) within +-8 %"
  person_walks:                # with a fixed target, the person also walks along the table, through the Kinects' views
    enabled: true
    first_s: 7.0               # every period_s from first_s on (between the reaches of person.idle)
    period_s: 18.0
    speed_mps: 1.0
    lane_x_m: 0.95             # along the operator's side of the table (world x)
    reach_y_m: 1.0             # out to this far along y and back, to alternate sides
    source: "no figure: a person passing along the table at walking pace (about 1 m/s); the lane passes under the operator-side Kinects, between them and the targets"
  color_depth_offset:          # the Kinect's colour is not captured with its depth: the colour of what moves is where it was up to max_offset_s earlier or later
    enabled: true
    max_offset_s: 0.0167
    source: "colour and depth are not triggered together (libfreenect2 #849, #141, #721): at 30 Hz each, up to half a frame apart"
  motion_blur:                 # the Kinect's colour exposure smears what moves
    enabled: true
    exposure_s: 0.020
    source: "colour integration up to 66 ms in dim light (libfreenect2 libfreenect2.hpp; auto-exposure drops to 15 fps); chosen 20 ms for a lit workcell. The wrist stereo's exposure is stereo_motion_blur's"
  hand_tremor:                 # the demonstrator's hand at rest: tremor and postural drift
    enabled: true
    tremor_amplitude_m: 0.0005
    tremor_hz: 9.0
    drift_sigma_m: 0.003
    drift_period_s: 6.0
    source: "no figure in our sources; chosen: physiological tremor (8-12 Hz, under a millimetre) and a few millimetres of postural drift"
  ball_yields:                 # the ball in the hand gives way when the tip pushes it (it is not a wall)
    enabled: true
    source: "the paper's ball is held by a person; a tip that pushes it moves it"
# The cell as built: mounts differ from the design (config/workcell.yaml) by these, and each
# sensor has its systematic errors, all drawn from `seed` below, whatever a run's seed; only
# calibration may find them (config/calibration.yaml is for this build). Translation sigma in m,
# rotation sigma in rad, per axis.
mount_error:
  seed: 7
  kinect_translation: 0.015
  kinect_rotation: 0.012
  stereo_translation: 0.004
  stereo_rotation: 0.015
person:
  height: 1.75
  standing: [1.15, 0.0]        # where the demonstrator stands (operator's side, +x)
  min_x: 0.85                  # never closer to the cell centre than this
  idle:                        # with a fixed target (bulls-eye, straw), the person shares the cell:
    first_s: 3.0               # every period_s, from first_s on, the hand reaches toward the target
    period_s: 9.0              # for reach_s, to reach_offset from it (m, world; +x is the person's side)
    reach_s: 3.0
    reach_offset: [0.22, 0.12, 0.10]
