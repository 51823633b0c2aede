# The segmented replanner (hybrid_vs.planning.replanner): eq. 1, eq. 2, the time parametrisation and the
# segment rules, and each target's goal. The workcell bounds and the yaw limit are in
# workcell.yaml; the joint limits in ur10.yaml; the TCP speed limit is the tcp_speed_limit arg.
rate_hz: 50.0          # the scheduler checks and plans at this rate (sim time)
# When the arm holds (hybrid_vs.planning.hold): an older joint state, or a target received longer
# ago, holds it. Both are a few times their topic's period (joint states at 125 Hz, the Master at 30 Hz).
hold:
  joint_state_timeout_s: 0.5
  target_timeout_s: 1.0
eq1:
  alpha: 0.8            # the paper's discount
  alpha_near: 1.0       # ... once the goal is closer than near_m
  near_m: 0.02
  yaw_hold_m: 0.03      # closer than this (horizontally) the yaw stays the tool's: a point target under
                        # the tip gives no direction
eq2:
  # Diagonal weights of |y* - y|^2_W1 + |a* - a|^2_W2 + |q* - q|^2_C: W1 on metres (1/m^2), W2
  # on the unit axis vector, C on radians (1/rad^2). Position dominates, then the axis; C only
  # picks, among the poses that reach X*, the one nearest the previous goal.
  w1: [10000.0, 10000.0, 10000.0]
  w2: [100.0, 100.0, 100.0]
  c: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
  max_iterations: 40
timing:
  limit_fraction: 0.9   # every joint and TCP limit is used at 90 %
  jerk: [30.0, 30.0, 30.0, 30.0, 30.0, 30.0]   # rad/s^3 (the UR has none; ruckig needs one)
  waypoint_dt_s: 0.05   # waypoints at most this far apart in time
  tcp_samples: 9        # points along the line where the tip speed is sampled
segments:
  hold_m: 0.002         # no segment for a goal closer than this to the tip
  max_goal_error_m: 0.01
  arrive_tol_rad: 0.005
  overrun_s: 1.0
  reference_tol_rad: 0.05  # resting where the last segment or stop ended, the next starts there (the controller's
                           # reference) if the measured joints, which lag it, are within this of it. Not
                           # tuned on any build: above the arm's 34 ms tracking lag (sim.yaml arm_response,
                           # from the UR client library) at the ~1 rad/s of a stop, with margin
  refusal_backoff_s: 0.1   # after the controller refuses a segment (its action's result), none for this long,
                           # doubled at each refusal in a row up to overrun_s, so the next starts from joints
                           # that caught up: a few times the arm's 34 ms lag; not tuned on any build
  approach_clearance_m: 0.02  # beyond the paper: a ball is approached from in front, never through it; where the
                              # line to its surface point digs into it, the tip goes out this far off the surface
                              # and around it first (hybrid_vs.planning.approach; 0: straight, the paper). Chosen
                              # on dev builds 3 and 5, not tuned: half the ball's radius
  approach_margin_m: 0.001    # ... a line that digs in no deeper than this goes straight (chosen, not tuned: 1 mm)
# The tip's goal for each target (scenarios.yaml `target`), and the scored tolerance.
goals:
  ball: {kind: sphere_surface, radius_m: 0.04, tolerance_m: 0.005}
  bullseye: {kind: point, tolerance_m: 0.005}
  smiley: {kind: point, offset_m: [0.0, 0.0, 0.0], tolerance_m: 0.01, press_m: 0.001}   # the mouth as seen: the paper's goal, the straw must touch it
                        # (it was 3 mm in front; 0 is the paper's goal, tried on dev build 7 only); press_m: half
                        # of segments.hold_m, so the tip's resting band [0, hold_m] in front of its goal is centred
                        # on the surface, not wholly in front of it (the straw stopped up to 2 mm short on dev build 3);
                        # press_m is the segments'; the velocity servo rests where it enters its deadband_m, and
                        # puts that edge at the segments' aim, derived, not tuned (half a deadband put it 2.25 mm
                        # in front of it; dev builds 1 and 3, 24 trials: 16 and 24 of 24)
  ball_standoff: {kind: sphere_surface, radius_m: 0.07, tolerance_m: 0.01, touches: false}   # the follow experiment: 3 cm off the 4 cm ball
  hand: {kind: point, offset_m: [0.0, 0.0, 0.10], axis: down, tolerance_m: 0.02, touches: false}
