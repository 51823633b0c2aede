# The pybullet bridge: what stands in for the UR10, the sensors and the targets.
# Times in s (simulated unless said), rates in Hz, lengths in m, angles in rad.
physics_dt: 0.004              # 250 Hz physics step
joint_state_rate: 125.0        # the CB3's control loop
clock_rate: 250.0              # /clock (Hz of sim time), every physics step: each node's sim-time
                               # resolution (the runner's and the bag's 50 Hz sampling rest on it)
truth_rate: 50.0               # /sim/target_truth
velocity_timeout: 0.1          # a velocity command older than this stops the arm (as the UR driver)
real_time_factor: 1.0          # sim s per wall s; 0 runs as fast as it can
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
