# The in-process fault injection (hybrid_vs.experiments.faults): what each fault does, in sim
# time (s). `python -m hybrid_vs.experiments --scenario ball --fault NAME` runs with one.
kinect_down:        # a Kinect tracker dies and is respawned: no frames from it while down
  doc: kinect1's tracker is down for down_s out of every period_s (killed, then respawned)
  camera: kinect1
  down_s: 4.0
  period_s: 8.0
drop_half:
  doc: every camera frame is lost with probability p
  p: 0.5
freeze:
  doc: kinect2 freezes after after_s and sends its last frame again and again, with its old stamp
  camera: kinect2
  after_s: 3.0
depth_holes:
  doc: every depth and disparity image gets `holes` rectangles of invalid data (Kinect 0 mm, stereo NaN), each up to max_side of the image's sides
  holes: 3
  max_side: 0.35
stereo_lost:
  doc: the stereo sensor goes dark for lost_s once the servo is in EinH within near_m of the target (the final approach)
  near_m: 0.06
  lost_s: 3.0
target_gone:
  doc: the demonstrator takes the target out of the cell for gone_s (longer than the Master's no_target_timeout_s) every period_s
  gone_s: 3.0
  period_s: 14.0
  first_s: 2.0
unreachable:
  doc: every `every`-th waypoint is replaced by one out of the arm's reach (beyond the workcell bounds, m in world)
  every: 3
  waypoint: [1.30, 0.0, 0.45]
occlusion:
  doc: a person's body (a torso-sized box) stands between the target and the Kinect nearest to it, `fraction` of the way to the camera, for on_s of every period_s from first_s
  fraction: 0.35
  on_s: 4.0
  period_s: 8.0
  first_s: 1.5
