# EtoH fusion (hybrid_vs.perception.fusion, the etoh_fusion node's ~max_age and ~rate defaults,
# and etoh.launch's fusion_max_age arg, which tests/unit/test_config_defaults.py checks agrees).
max_age_s: 0.5    # a Kinect detection older than this is not fused (s: 2.5 frames at 5 Hz)
rate_hz: 30.0     # fused estimates per second (Hz, sim)
