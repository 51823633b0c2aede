# Scenarios: the tool mounted, the props in the cell, the target the servo goes to, where the
# arm starts and what the demonstrator does. Positions in m (world), joint angles in rad.
defaults:
  home_q: [-0.977, -0.422, -2.047, -0.672, -0.594, -1.571]   # tip at (-0.15, 0, 0.60), pointing +x
  # A trial (a scenario's `trial` overrides): it times out after timeout_s; it has converged when
  # the servo's own view stays within the goal's tolerance for settle_s, judged at check_rate_hz
  # (sim) in both runners.
  trial: {timeout_s: 20.0, settle_s: 0.5, check_rate_hz: 50.0}
scenarios:
  idle:
    doc: The cell at rest; the ball held still in view of every Kinect and of the stereo sensor.
    tool: touch
    props: [ball]
    target: ball
    etoh_profile: ball
    einh_profile: ball
    demonstrator: {waypoints: [[-0.05, 0.0, 0.60]], speed: 0.1, pause: 1.0}
  ball:
    doc: Ball touching (the paper's Table I); the demonstrator holds the ball at 22 waypoints.
    tool: touch
    props: [ball]
    target: ball
    etoh_profile: ball
    einh_profile: ball
    demonstrator:
      speed: 0.15
      pause: 8.0
      # 8 corners, 6 face centres and the midpoints of the 4 width edges and 4 height edges of a
      # box 1.0 m wide (y), 0.5 m high (z), 0.5 m deep (x), centred at (0.15, 0, 0.60).
      waypoints:
        - [-0.10, -0.50, 0.35]
        - [-0.10, 0.00, 0.35]
        - [-0.10, 0.50, 0.35]
        - [-0.10, 0.50, 0.60]
        - [-0.10, 0.00, 0.60]
        - [-0.10, -0.50, 0.60]
        - [-0.10, -0.50, 0.85]
        - [-0.10, 0.00, 0.85]
        - [-0.10, 0.50, 0.85]
        - [0.40, 0.00, 0.85]
        - [0.15, 0.00, 0.85]
        - [0.15, -0.50, 0.60]
        - [0.15, 0.50, 0.60]
        - [0.15, 0.00, 0.35]
        - [0.40, 0.50, 0.35]
        - [0.40, 0.00, 0.35]
        - [0.40, -0.50, 0.35]
        - [0.40, -0.50, 0.60]
        - [0.40, 0.00, 0.60]
        - [0.40, 0.50, 0.60]
        - [0.40, 0.50, 0.85]
        - [0.40, -0.50, 0.85]
  bullseye:
    doc: Bulls-eye aiming (Table I); the bulls-eye stands still at 3 locations, facing the arm; the arm servos the pointer's tip to its centre from 4 start poses, twice each (24 trials); the error is the tip's distance to the centre.
    tool: pointer
    props: [bullseye]
    target: bullseye
    target_pose: {xyz: [0.30, 0.0, 0.55], yaw: 3.141592653589793}   # the first location
    etoh_profile: bullseye
    einh_profile: bullseye
    locations:                        # the bulls-eye's centre (world); it faces -x, toward the arm
      - [0.30, 0.0, 0.55]
      - [0.25, 0.35, 0.72]
      - [0.35, -0.30, 0.45]
    start_tips:                       # the tip at the 4 start poses (world), in the home orientation
      - [-0.20, 0.30, 0.80]
      - [-0.20, -0.30, 0.80]
      - [-0.20, 0.30, 0.40]
      - [-0.20, -0.30, 0.40]
    repeats: 2
    demonstrator: {waypoints: [[0.0, 0.0, 0.5]], speed: 0.1, pause: 1.0}
  straw:
    doc: Straw to mouth (Table I); the smiley box (0.6 kg, dynamic) rests on a pedestal at 6 locations, its face toward the arm; the straw's tip is servoed to the mouth from 4 start poses (24 trials). Success - the tip ends touching the mouth (within 2 mm of its surface, inside its outline) and the box has not been pushed.
    tool: straw
    props: [smiley, pedestal]
    target: smiley
    target_pose: {xyz: [0.35, 0.0, 0.55], yaw: 3.141592653589793}   # the box's centre; the face looks -x
    etoh_profile: mouth
    einh_profile: mouth
    locations:                        # the box's centre (world)
      - [0.35, 0.0, 0.55]
      - [0.30, 0.30, 0.65]
      - [0.40, -0.30, 0.50]
      - [0.30, -0.15, 0.72]
      - [0.42, 0.25, 0.48]
      - [0.35, 0.10, 0.62]
    start_tips:
      - [-0.20, 0.30, 0.80]
      - [-0.20, -0.30, 0.80]
      - [-0.20, 0.30, 0.40]
      - [-0.20, -0.30, 0.40]
    repeats: 1
    pushed_m: 0.01                    # the box moved farther than this: the straw pushed it
    demonstrator: {waypoints: [[0.0, 0.0, 0.5]], speed: 0.1, pause: 1.0}
  hand:
    doc: Item to hand (Table I); the gripper picks the green cube from its stand and delivers it to the demonstrator's moving, pink-gloved hand at 12 locations, releasing it 10 cm above the palm with the tool pointing down. Success - the cube comes to rest on the palm.
    tool: gripper
    props: [hand, cube, pedestal]
    target: hand
    etoh_profile: glove
    einh_profile: palm
    pick:
      cube: [-0.15, -0.45, 0.44]      # the cube's centre on its stand (world)
      above: 0.12                     # m above it for the approach and the lift
      grip: 0.0225                    # each finger's travel from open to hold the 4 cm cube (m)
    rest_s: 1.5                       # after the release, before the cube's place is scored
    demonstrator:
      speed: 0.10
      pause: 8.0
      waypoints:                      # the palm's centre (world), palm up
        - [0.20, 0.00, 0.45]
        - [0.25, 0.25, 0.40]
        - [0.15, -0.25, 0.50]
        - [0.30, 0.10, 0.55]
        - [0.10, 0.20, 0.45]
        - [0.25, -0.10, 0.38]
        - [0.35, 0.25, 0.50]
        - [0.15, -0.30, 0.42]
        - [0.30, -0.25, 0.55]
        - [0.10, 0.05, 0.55]
        - [0.35, 0.00, 0.42]
        - [0.20, 0.30, 0.52]
  tracking_etoh:
    doc: EtoH tracking accuracy (the paper's "Tracking Accuracy"); the red ball fixed to the tool tip moves along a path at 10 cm/s; the error is the fused EtoH estimate against the truth.
    tool: touch
    props: [ball]
    target: ball
    target_on_tip: true
    tip_offset: [0.0, 0.0, 0.04]      # the ball's centre, in the tip frame
    etoh_profile: ball
    einh_profile: ball
    path:
      speed: 0.10
      waypoints:                      # tip positions (world); the tool keeps the home orientation
        - [-0.15, -0.35, 0.45]
        - [0.25, -0.35, 0.45]
        - [0.25, 0.35, 0.50]
        - [-0.15, 0.35, 0.80]
        - [0.10, 0.00, 0.70]
        - [-0.15, -0.35, 0.45]
    demonstrator: {waypoints: [[0.0, 0.0, 0.5]], speed: 0.1, pause: 1.0}
  follow:
    doc: Following (beyond the paper); the demonstrator holds the ball at a path's start until the servo has it in EinH, then carries it without pause round a circle and a figure eight at 5-20 cm/s, 60 s a speed; the tip keeps 3 cm off its surface, and the score is its distance from that goal point while the ball moves.
    tool: touch
    props: [ball]
    target: ball
    goal: ball_standoff               # replanner.yaml goals: the tip follows 3 cm off the ball
    etoh_profile: ball
    einh_profile: ball
    demonstrator: {waypoints: [[0.25, 0.0, 0.50]], speed: 0.1, pause: 1.0}
    # Closed paths in the vertical plane x = 0.25 m, in front of the arm (hybrid_vs.sim.demonstrator.PathDemonstrator)
    paths:
      circle: {kind: circle, centre: [0.25, 0.0, 0.60], width_m: 0.30, height_m: 0.30}
      figure_eight: {kind: figure_eight, centre: [0.25, 0.0, 0.60], width_m: 0.50, height_m: 0.25}
    speeds_mps: [0.05, 0.10, 0.15, 0.20]
    duration_s: 60.0                  # at each speed, on each path
    warmup_s: 5.0                     # not scored: the servo catches up
    lead_in_s: 3.0                    # the ball is carried onto the path's start first, and held there until caught
  tracking_etoh_corners:
    doc: EtoH tracking in the table's corners (the paper's registration error reaches 5 cm there); the demonstrator holds the ball still near each corner of the table, low and high, for a few seconds; the error is the fused EtoH estimate against the truth while it is held. A trial is one hold.
    tool: touch
    props: [ball]
    target: ball
    etoh_profile: ball
    einh_profile: ball
    settle: 0.5                       # s of each hold not scored: fusion sees the ball at rest first
    demonstrator:
      speed: 0.3
      pause: 3.0
      loop: true
      # 0.25 m in from each corner of the 1.8 m table, at 0.15 m and 0.55 m above it
      waypoints:
        - [0.65, 0.65, 0.15]
        - [0.65, -0.65, 0.15]
        - [-0.65, -0.65, 0.15]
        - [-0.65, 0.65, 0.15]
        - [-0.65, 0.65, 0.55]
        - [-0.65, -0.65, 0.55]
        - [0.65, -0.65, 0.55]
        - [0.65, 0.65, 0.55]
  tracking_einh:
    doc: EinH tracking accuracy; the bulls-eye is static and the arm places the stereo sensor in front of it, within its 45 deg view and 0.20-0.40 m range, from several poses; the error is the EinH estimate against the truth.
    tool: pointer
    props: [bullseye]
    target: bullseye
    target_pose: {xyz: [0.30, 0.0, 0.55], yaw: 3.141592653589793}   # facing -x, toward the arm
    etoh_profile: bullseye
    einh_profile: bullseye
    # Stereo viewpoints: distance (m) along the sensor's axis to the target, and the direction
    # from the target to the sensor as azimuth / elevation (rad) off the target's normal.
    viewpoints:
      - [0.26, 0.0, 0.0]
      - [0.30, 0.25, 0.0]
      - [0.30, -0.25, 0.0]
      - [0.34, 0.0, 0.25]
      - [0.34, 0.0, -0.2]
      - [0.28, 0.35, 0.15]
      - [0.32, -0.35, -0.15]
      - [0.36, 0.15, 0.1]
    hold: 1.5                         # s at each viewpoint
    demonstrator: {waypoints: [[0.0, 0.0, 0.5]], speed: 0.1, pause: 1.0}
