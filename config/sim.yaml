# The pybullet bridge: what stands in for the UR10, the sensors and the targets.
# Times in s (simulated unless said), rates in Hz, lengths in m, angles in rad.
physics_dt: 0.004              # 250 Hz physics step
joint_state_rate: 125.0        # the CB3's control loop
truth_rate: 50.0               # /sim/target_truth
velocity_timeout: 0.1          # a velocity command older than this stops the arm (as the UR driver)
real_time_factor: 1.0          # sim s per wall s; 0 runs as fast as it can
render_workers: 2              # processes that render the cameras in parallel
seed: 7                        # the hidden mount errors and every noise draw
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
  noise: {}                    # KinectNoiseParams overrides (hybrid_vs.sim.camera_models)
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
# Mounts as built differ from the design (config/workcell.yaml) by these, drawn once from `seed`;
# only calibration may find them. Translation sigma in m, rotation sigma in rad, per axis.
mount_error:
  kinect_translation: 0.015
  kinect_rotation: 0.012
  stereo_translation: 0.004
  stereo_rotation: 0.015
person:
  height: 1.75
  standing: [1.15, 0.0]        # where the demonstrator stands (operator's side, +x)
  min_x: 0.85                  # never closer to the cell centre than this
