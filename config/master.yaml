# The Master (hybrid_vs.master): switching between the EtoH and EinH sensors, and the Kinects
# that fusion uses. Times are sim seconds, distances metres.
rate_hz: 30.0                 # decisions per second
switching:
  mode: hybrid                # hybrid | kinect_only (the mode launch arg overrides it)
  hysteresis_m: 0.05          # EtoH -> EinH once the target is this far inside the EinH frustum
  inside_dwell_s: 1.0         # ... or once it has been inside it at all for this long without a break
                              # (0: the margin only, the paper's rule); the follow's goal, 3 cm off the
                              # ball, lies ~4.4 cm inside the near face on dev build 1 (its circle never started)
  einh_max_age_s: 0.35        # a stereo detection older than this counts as lost: at 10 Hz with its
                              # 0.1 s latency, one missed frame is tolerated, two are a loss
  etoh_max_age_s: 0.6         # an EtoH estimate older than this is not used (5 Hz Kinects)
  no_target_timeout_s: 2.0    # no estimate at all for this long: no target, the arm holds
  camera_agree_m: 0.08        # a Kinect farther than this from the others' median is left out
