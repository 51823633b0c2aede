# The final approach's velocity servo (hybrid_vs.planning.velocity), the target prediction that
# aims it (hybrid_vs.perception.prediction) and the handover between it and the segmented
# replanner (hybrid_vs.planning.handover). Every value is chosen (none read from the simulator's
# truth); the joint and TCP limits are ur10.yaml's and the tcp_speed_limit arg.
controller: segmented     # segmented: the paper's method throughout; hybrid: the velocity servo near the goal
servo:
  gain_per_s: 3.0               # tip velocity per metre of error (1/s); 8 overshoots into the ball and pushes it (dev build 3)
  moving_gain_per_s: 8.0        # ... across the tool axis while the target moves: 3, 5, 8, 12 tried on dev build 3's follow (8 best)
  axis_gain_per_s: 2.0          # the tool axis turns toward eq. 1's a* at this rate per radian (1/s)
  max_axis_rate_rad_s: 0.5      # ... and no faster (rad/s)
  speed_fraction: 0.9           # of tcp_speed_limit
  limit_fraction: 0.9           # of each joint's velocity and acceleration limit
  jerk: [30.0, 30.0, 30.0, 30.0, 30.0, 30.0]   # rad/s^3, as replanner.yaml's timing
  singular_value_threshold: 0.05   # the tip Jacobian's smallest singular value where damping starts
  damping_max: 0.05
  condition_slowdown: 60.0      # the workcell's poses are 10-30 (home: 28); near the wrist's singularity > 100; raised from 40 on dev build 3
  condition_halt: 150.0         # raised from 80 with it (dev build 3)
  joint_limit_margin_rad: 0.1   # as MoveIt Servo's joint_limit_margin
  deadband_m: 0.0025            # closer to the goal than this: zero velocity (out again at twice it); 1 mm ratchets the ball away on noise (dev build 3)
  ball_rest_m: 0.00125          # a ball the tip touches: the band's near edge this far in front of its seen surface, where the tip rests (half the band; 2.5 = deadband_m put the goal on the surface and the tip rested 1.1-1.9 mm off it by its own estimate; 0 never halts, and 2 of 44 did not converge; chosen on dev builds 1 and 3, 38 -> 42 of 44, 2 and 4: 43 -> 44)
  joint_state_timeout_s: 0.05   # six joint-state periods at 125 Hz
  target_timeout_s: 0.4         # the stereo's 0.1 s latency and 0.1 s period, twice over
prediction:
  model: constant_acceleration  # or constant_velocity (the issue's); dev builds 3 and 1, follow at 15 cm/s: 12.3 -> 7.8 mm (build 3), the eight 14.5 -> 10.5 mm (build 1)
  jerk_std_mps3: 1.0            # the white jerk of constant_acceleration; 0.5, 1, 3, 6 tried on dev build 3's figure eight (1 and 3 alike, 1 the better on the circle)
  accel_std_mps2: 1.0           # a hand's motion: changes of speed of ~1 m/s^2 (constant_velocity's white acceleration; constant_acceleration's starting spread); 0.3 and 0.5 lag on the follow circle, dev build 3
  measurement_std_m: 0.004      # an EinH estimate's scatter, about; EtoH's is larger
  gate_sigma: 6.0               # farther from the prediction: an outlier, left out ...
  max_rejections: 3             # ... unless this many in a row were (the target moved: start again)
  reset_after_s: 0.5
  max_horizon_s: 0.3            # never predict farther past the last estimate
  rest_speed_mps: 0.03          # slower than this the target rests (no feed-forward; the deadband applies) ...
  rest_window_s: 0.6            # ... on a line through this long of estimates (6 at 10 Hz: ~1 cm/s of scatter)
handover:
  enter_m: 0.30                 # in EinH (the stereo sees 0.20-0.40 m), the goal nearer than this
  leave_m: 0.40
  fallback_after_s: 0.5
  rest_speed_rad_s: 0.01
  max_condition: 60.0           # the velocity servo takes over only where it runs at full speed (= servo.condition_slowdown; dev build 3)
