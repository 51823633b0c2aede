# The Kinects' extrinsics refined online from the stereo (hybrid_vs.calibration.online): while the
# Master is in EinH, each Kinect's sighting of the target is paired with the stereo's estimate at
# the same stamp, and each Kinect's pose is nudged, at a limited rate, toward the one that brings
# its sightings onto the stereo's. Lengths in m, angles in rad, times in s (sim or ROS time).
# Every value was chosen from the figure its comment names (a driver's stamp error, the
# calibration's and the stereo's measured errors), before any run; none was tuned on a build.
enabled: false                    # the experiments' --refine and refinement:=true turn it on
max_stereo_gap_s: 0.1             # a sighting is paired with the stereo interpolated between two estimates at most this far apart
max_speed_mps: 0.10               # pairs while the target moves faster are dropped: two drivers' stamps, each off by ~8 ms, are 1.1 mm apart at 0.1 m/s, under sigma_pair_m
max_disagreement_m: 0.05          # pairs farther apart than this are dropped (a wrong blob, an occlusion): the calibration's own 4 cm outlier check, and a margin
min_pairs: 50                     # a Kinect is refined once it has this many pairs
window_pairs: 400                 # the most recent pairs of a Kinect that a refinement uses
update_period_s: 5.0              # how often the poses are refined
sigma_pair_m: 0.005               # a pair's error: the stereo's EinH error (4-7 mm on held-out builds)
prior_translation_m: 0.01         # the calibration's uncertainty, which holds the pose near it: the bundle calibration's error
prior_rotation_rad: 0.005
max_translation_m_per_min: 0.006  # no frame moves faster than this (m per minute of stamps)
max_rotation_rad_per_min: 0.003
