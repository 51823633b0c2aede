# What /diagnostics judges (hybrid_vs.ros.tracker_node, diagnostic_updater's FrequencyStatus and
# TimeStampStatus). Rates in Hz of the node's clock (sim time in simulation), ages in s.
# The bands hold both the simulated cell (Kinects at 5 Hz, the stereo at 10 Hz: config/sim.yaml)
# and the real one (kinect2_bridge's sd topics at up to 30 Hz).
inputs:
  kinect: {min_hz: 2.5, max_hz: 45.0}
  stereo: {min_hz: 5.0, max_hz: 45.0}
window_s: 5                  # the frequency is measured over this many updates (one a second)
max_age_s: 0.5               # a frame stamped longer ago than this when it arrives: ERROR
stale_after_s: 12.0          # no frame for this long: STALE, well after the frequency's ERROR (no event in window_s updates)
